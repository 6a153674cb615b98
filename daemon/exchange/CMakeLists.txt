# hdt_exchange: the shared-memory torque exchange with external clients (layout, RT reader/publisher,
# freshness policy: header-only; segment creation/opening: exchange_segment.cpp). Used by hdtorqued
# for axes with reference.type external (daemon/hdtorqued/external_reference.h).
add_library(hdt_exchange STATIC exchange_segment.cpp)
target_include_directories(hdt_exchange PUBLIC ${PROJECT_SOURCE_DIR})
hdt_warnings(hdt_exchange)
