"""scenec.emit"""
