"""scenec.geometry"""
