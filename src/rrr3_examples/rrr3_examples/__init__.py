"""rrr3_examples: extending the 3-RRR cell from a package of one's own (docs/extending.md).

``example_ctc``: a computed-torque PD in joint space, a controller plug-in (entry-point group
``rrr3_control.controllers``).
"""
