// A soft studio light for scenes/area_light.place: an area light (6 x 6 lamps on a 2 x 2
// square, adaptive, not jittered, so renders stay deterministic), pulled in with pov_include.
light_source {
  <-5, 6, 4>
  color rgb 1.15
  area_light <2.5, 0, 0>, <0, 0, 2.5>, 6, 6
  adaptive 1
  circular
  orient
}
