"""scenec.lang"""
