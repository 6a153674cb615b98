# hdt_control_design: the design toolbox of the control law (non-RT; Eigen): LTI design and
# discretisation, the TorqueController's design (design_torque_controller), the AFC loop stability
# check, the controller proposal from an identified model (`hdtorquectl design`), ripple metrics.
add_library(hdt_control_design STATIC
  lti.cpp design_torque_controller.cpp afc_stability.cpp design.cpp ripple_metrics.cpp)
target_include_directories(hdt_control_design PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_control_design PUBLIC hdt_control PRIVATE Eigen3::Eigen)
hdt_warnings(hdt_control_design)

# hdt_control_yaml: loads the control Configs from a ConfigNode (non-RT).
add_library(hdt_control_yaml STATIC control_yaml.cpp)
target_include_directories(hdt_control_yaml PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_control_yaml PUBLIC hdt_control_design hdt_common)
hdt_warnings(hdt_control_yaml)
