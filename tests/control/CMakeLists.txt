hdt_add_test(NAME test_control_lti SOURCES lti_test.cpp LIBS hdt_control LABEL unit)
hdt_add_test(NAME test_control_alloc SOURCES alloc_test.cpp LIBS hdt_control LABEL unit)
hdt_add_test(NAME test_control SOURCES controller_test.cpp LIBS hdt_control hdt_control_yaml hdt_plant LABEL unit)
hdt_add_test(NAME test_control_closed_loop SOURCES closed_loop_test.cpp LIBS hdt_sim LABEL unit TIMEOUT 300)
