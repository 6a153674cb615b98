hdt_add_test(NAME plant_test SOURCES plant_test.cpp LIBS hdt_plant LABEL unit)
hdt_add_test(NAME plant_alloc_test SOURCES plant_alloc_test.cpp LIBS hdt_plant hdt_test_alloc_counter LABEL unit)
hdt_add_test(NAME plant_gear_test SOURCES plant_gear_test.cpp LIBS hdt_plant LABEL unit)
