hdt_add_test(NAME test_ident_fit SOURCES fit_test.cpp LIBS hdt_ident LABEL unit)
hdt_add_test(NAME test_ident_excitation SOURCES excitation_test.cpp LIBS hdt_ident LABEL unit)
hdt_add_test(NAME test_ident_record SOURCES record_test.cpp LIBS hdt_ident LABEL unit)
