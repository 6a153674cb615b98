# hdt_ident: frequency-response identification of the actuator from a recorded periodic excitation
# (excitation tables, record CSV, FRF estimate, continuous-time fit, result YAML). Non-RT.
# hdtorque-ident: its command line.
add_library(hdt_ident STATIC dft.cpp excitation.cpp record.cpp frf.cpp fit.cpp nonlinearity.cpp ident_report.cpp bode_plot.cpp)
target_include_directories(hdt_ident PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ident PUBLIC hdt_control_design Eigen3::Eigen)
hdt_warnings(hdt_ident)

add_executable(hdtorque-ident hdtorque_ident.cpp)
target_link_libraries(hdtorque-ident PRIVATE hdt_ident hdt_common)
hdt_warnings(hdtorque-ident)
install(TARGETS hdtorque-ident RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/plot_bode.py DESTINATION ${CMAKE_INSTALL_DATADIR}/hdtorque
        COMPONENT hdtorque)
# The same place in the build tree (build/bin/../share/hdtorque), so that the programs find the
# script relative to themselves there too (bode_plot.h).
configure_file(${PROJECT_SOURCE_DIR}/tools/plot_bode.py ${CMAKE_BINARY_DIR}/share/hdtorque/plot_bode.py COPYONLY)

# hdtorque-ident-bench: the time to build an excitation table (non-RT, before a run), per length.
if(HDT_BUILD_BENCHMARKS)
  add_executable(hdtorque-ident-bench ident_bench.cpp)
  target_link_libraries(hdtorque-ident-bench PRIVATE hdt_ident benchmark::benchmark)
  hdt_warnings(hdtorque-ident-bench)
endif()
