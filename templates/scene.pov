// $header
// Generated: edit the scene file and recompile instead of editing this file.
// Each block below follows a comment naming the .place line it came from.
#version 3.7;

global_settings {
  assumed_gamma 1.0
  max_trace_level 8
}

$camera

$lights
$background

$includes

$raw

$objects
