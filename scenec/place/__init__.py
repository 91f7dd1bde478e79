"""scenec.place"""
