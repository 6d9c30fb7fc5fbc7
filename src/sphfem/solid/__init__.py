"""Total-Lagrangian finite elements for elastic baffles and plates (docs/method.md section 3).

mesh.py builds structured quadrilateral meshes and their boundary; element.py
is the four-node quadrilateral with incompatible modes (St Venant-Kirchhoff);
assembly.py sums elements into sparse matrices with a pattern computed once;
dynamics.py is Wilson-theta and the static Newton solver. Nothing here knows
about the fluid.
"""
