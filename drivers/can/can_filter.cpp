#include "drivers/can/can_filter.h"

namespace hdtorque::can {

struct can_filter to_kernel_filter(const CanFilter& f) noexcept {
  struct can_filter k {};
  const canid_t id_mask = f.extended ? CAN_EFF_MASK : CAN_SFF_MASK;
  k.can_id = (f.id & id_mask) | (f.extended ? CAN_EFF_FLAG : 0U);
  k.can_mask = (f.mask & id_mask) | CAN_EFF_FLAG | (f.remote_too ? 0U : CAN_RTR_FLAG);
  if (f.invert) k.can_id |= CAN_INV_FILTER;
  return k;
}

canid_t kernel_can_id(const CanFrame& frame) noexcept {
  if (frame.error) return (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  canid_t id = frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  if (frame.rtr) id |= CAN_RTR_FLAG;
  return id;
}

bool kernel_filter_passes(const struct can_filter& f, const CanFrame& frame) noexcept {
  if (frame.error) return false;  // error frames only reach the error-mask receivers
  // As find_rcv_list() in net/can/af_can.c normalises a filter when it is registered.
  const bool inverted = (f.can_id & CAN_INV_FILTER) != 0U;
  canid_t mask = f.can_mask;
  if ((mask & CAN_ERR_FLAG) != 0U) return false;  // an error-frame subscription, not a data filter
  if ((mask & CAN_EFF_FLAG) != 0U && (f.can_id & CAN_EFF_FLAG) == 0U) {
    mask &= (CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG);
  }
  const canid_t want = f.can_id & mask;
  const bool match = (kernel_can_id(frame) & mask) == want;
  return inverted ? !match : match;
}

}  // namespace hdtorque::can
