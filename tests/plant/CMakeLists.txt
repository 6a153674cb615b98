hdt_add_test(NAME plant_test SOURCES plant_test.cpp LIBS hdt_plant LABEL unit)
