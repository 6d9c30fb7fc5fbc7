"""The coupling of fluid and solid (docs/method.md section 4): node-to-segment contact.

contact.py finds fluid particles whose predicted position lies inside a solid
(invaders) and, for each, the boundary segment, the parameter eta along it, the
outward normal and the invasion vector O back to the surface. It knows only
points and segments: neither the fluid nor the solid solver.
"""
