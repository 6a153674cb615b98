# CiA 402 state machine tables (no bus).
hdt_add_test(NAME cia402_test SOURCES cia402_test.cpp LIBS hdt_cia402 LABEL unit)
