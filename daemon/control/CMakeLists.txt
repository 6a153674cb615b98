# hdt_control: the control law as pure computation (no I/O, no YAML): LTI design and
# discretisation, biquad cascades, IMC + DOB + AFC, angle/speed estimation, references, ripple metrics.
add_library(hdt_control STATIC
  lti.cpp afc.cpp afc_guard.cpp afc_map.cpp afc_stability.cpp design.cpp controller.cpp angle_estimator.cpp reference.cpp ripple_metrics.cpp)
target_include_directories(hdt_control PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_control PUBLIC Eigen3::Eigen)
hdt_warnings(hdt_control)

# hdt_control_yaml: loads the control Configs from a ConfigNode (non-RT).
add_library(hdt_control_yaml STATIC control_yaml.cpp)
target_include_directories(hdt_control_yaml PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_control_yaml PUBLIC hdt_control hdt_common)
hdt_warnings(hdt_control_yaml)
