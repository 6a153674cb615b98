hdt_add_test(NAME test_common SOURCES config_node_test.cpp result_test.cpp LIBS hdt_common LABEL unit)
