"""scenec.spline"""
