# hdt_exchange: the service's side of the shared-memory torque exchange with external clients, on
# the public layout hdtorque::exchange (include/hdtorque/exchange.h): RT reader/publisher, freshness
# policy (header-only), segment creation/opening (exchange_segment.cpp). Used by hdtorqued for axes
# with reference.type external (daemon/law/external_reference.h).
add_library(hdt_exchange STATIC exchange_segment.cpp)
target_include_directories(hdt_exchange PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_exchange PUBLIC hdtorque::exchange)
hdt_warnings(hdt_exchange)
