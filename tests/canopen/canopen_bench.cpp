// Cost of the protocol pieces on the RT path (and of the non-RT frame log, for comparison).
//   build/tests/canopen_bench
#include <benchmark/benchmark.h>

#include "drivers/canopen/boot.h"
#include "drivers/canopen/frame_log.h"
#include "drivers/canopen/object_dictionary.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo_server.h"
#include "drivers/canopen/sync.h"
#include "drivers/cia402/master.h"

namespace hdtorque::canopen {
namespace {

void BM_Tpdo1Unpack(benchmark::State& st) {
  const PdoMapping m = BootConfig::default_cst(1).pdos[1].mapping;
  can::CanFrame f;
  f.id = 0x181;
  f.len = 8;
  f.data = {0x37, 0x06, 0xC2, 0x01, 0x0A, 0x1A, 0x00, 0x00};
  std::uint64_t v[3];
  for (auto _ : st) {
    benchmark::DoNotOptimize(pdo_unpack(m, f, v));
    benchmark::DoNotOptimize(v);
  }
}
BENCHMARK(BM_Tpdo1Unpack);

void BM_Rpdo1Pack(benchmark::State& st) {
  const PdoMapping m = BootConfig::default_cst(1).pdos[0].mapping;
  can::CanFrame f;
  std::uint64_t v[2] = {0x0F, 1000};
  for (auto _ : st) {
    benchmark::DoNotOptimize(pdo_pack(m, v, f));
    benchmark::DoNotOptimize(f);
    ++v[1];
  }
}
BENCHMARK(BM_Rpdo1Pack);

void BM_Cia402MasterStep(benchmark::State& st) {
  cia402::MasterStateMachine m;
  m.set_target(cia402::Target::operation_enabled);
  std::uint16_t sw = 0x0637;
  for (auto _ : st) {
    benchmark::DoNotOptimize(m.step_from_rt(sw));
    sw ^= 0x0400;
  }
}
BENCHMARK(BM_Cia402MasterStep);

void BM_SyncProduce(benchmark::State& st) {
  SyncProducer p;
  for (auto _ : st) benchmark::DoNotOptimize(p.next_from_rt());
}
BENCHMARK(BM_SyncProduce);

void BM_SdoServerExpeditedUpload(benchmark::State& st) {
  ObjectDictionary od;
  od.add_var(0x1000, 0, "Device type", DataType::unsigned32, Access::read_only, 0x00020192);
  SdoServer srv(od, 1);
  can::CanFrame req = encode_sdo_upload_initiate(1, 0x1000, 0);
  for (auto _ : st) benchmark::DoNotOptimize(srv.on_frame(req, 0));
}
BENCHMARK(BM_SdoServerExpeditedUpload);

void BM_DescribeFrameNonRt(benchmark::State& st) {
  const can::CanFrame f = encode_sdo_download_expedited(1, 0x6060, 0, std::array<std::uint8_t, 1>{10});
  for (auto _ : st) benchmark::DoNotOptimize(describe_frame(f));
}
BENCHMARK(BM_DescribeFrameNonRt);

}  // namespace
}  // namespace hdtorque::canopen

BENCHMARK_MAIN();
