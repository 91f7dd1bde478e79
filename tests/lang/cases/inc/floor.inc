// a POV-Ray file whose name clashes with the solid `floor`s include
