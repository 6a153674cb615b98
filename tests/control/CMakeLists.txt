hdt_add_test(NAME test_control_lti SOURCES lti_test.cpp LIBS hdt_control_design LABEL unit)
# The RT controller from a hand-built design, linked without the design library.
hdt_add_test(NAME test_control_from_design SOURCES controller_from_design_test.cpp LIBS hdt_control LABEL unit)
hdt_add_test(NAME test_control_alloc SOURCES alloc_test.cpp LIBS hdt_control_design hdt_test_alloc_counter LABEL unit)
hdt_add_test(NAME test_control SOURCES controller_test.cpp LIBS hdt_control hdt_control_yaml hdt_plant LABEL unit)
hdt_add_test(NAME test_control_closed_loop SOURCES closed_loop_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
hdt_add_test(NAME test_control_sim_cli SOURCES sim_cli_test.cpp LIBS hdt_common LABEL unit)
add_dependencies(test_control_sim_cli hdtorque-sim)
hdt_add_test(NAME test_control_ripple SOURCES ripple_metrics_test.cpp LIBS hdt_control_design LABEL unit)
hdt_add_test(NAME test_control_adaptation_safety SOURCES adaptation_safety_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
hdt_add_test(NAME test_control_guard_log SOURCES guard_log_test.cpp LIBS hdt_axis_law LABEL unit)
hdt_add_test(NAME test_control_afc_stability SOURCES afc_stability_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
hdt_add_test(NAME test_control_design SOURCES design_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
hdt_add_test(NAME test_control_design_cli SOURCES design_cli_test.cpp LIBS hdt_common LABEL unit)
add_dependencies(test_control_design_cli hdtorquectl)
hdt_add_test(NAME test_control_afc_guard SOURCES afc_guard_test.cpp LIBS hdt_control hdt_control_yaml LABEL unit)
hdt_add_test(NAME test_control_harmonic_snapshot SOURCES harmonic_snapshot_test.cpp LIBS hdt_axis_law LABEL unit)
# The AFC through a speed sweep across the first resonance (config/scenarios/speed_sweep.yaml).
hdt_add_test(NAME test_control_speed_sweep SOURCES speed_sweep_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
hdt_add_test(NAME test_control_afc_switch_on SOURCES afc_switch_on_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
# The AFC on the gear as it is (real_gear_commissioned.yaml) at 1 rps: the notch-quality cap.
hdt_add_test(NAME test_control_real_gear_afc SOURCES real_gear_afc_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
# The AFC's warm-start map (afc_map.h): a learnt map, a map of the opposite phase, bins and recording.
hdt_add_test(NAME test_control_afc_map SOURCES afc_map_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
# The reference preview (reference.preview): gravity tracking and steps, nominal and mismatched plants.
hdt_add_test(NAME test_control_preview SOURCES preview_test.cpp LIBS hdt_sim hdt_control_yaml LABEL unit TIMEOUT 300)
