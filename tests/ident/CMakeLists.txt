hdt_add_test(NAME test_ident_fit SOURCES fit_test.cpp LIBS hdt_ident LABEL unit)
