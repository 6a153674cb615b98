# hdt_control: the RT control law as pure computation (no I/O, no YAML, no matrix library, no design): biquad
# cascades, IMC + DOB + AFC, the AFC's guard and warm-start map, angle/speed estimation, references.
# A TorqueController is constructed from a ControllerDesign, which the design library computes.
add_library(hdt_control STATIC
  filters.cpp afc.cpp afc_guard.cpp afc_map.cpp controller.cpp angle_estimator.cpp reference.cpp)
target_include_directories(hdt_control PUBLIC ${PROJECT_SOURCE_DIR})
hdt_warnings(hdt_control)
