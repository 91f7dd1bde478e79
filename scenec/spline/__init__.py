"""scenec.spline: pure numeric B-spline kernels (no scene knowledge, no I/O).

knots (clamped knot vectors, Greville abscissae), basis (P&T A2.1-A2.3), curve, surface,
trivariate (the FFD F with its Jacobian; the lattice layout is drawn there), fit (P&T Ch. 9),
insert (A5.4 refinement, Bezier extraction), compose (exact Bezier pieces of F along segments).
Degree p throughout; the paper's order is o = p + 1.
"""
