// Register access to Aravis' ArvFakeCamera (the register model under hw_sim's
// simulated camera), held as void* by code that does not include arv.h in its
// headers. Private to hw_sim/camera (sim_camera.cpp, gv_device.cpp).
#pragma once

#include <arv.h>

namespace blurmatch::hwsim::fake_registers {

inline guint32 read(void* fake, guint32 address) {
  guint32 v = 0;
  arv_fake_camera_read_register(static_cast<ArvFakeCamera*>(fake), address, &v);
  return v;
}

inline void write(void* fake, guint32 address, guint32 value) {
  arv_fake_camera_write_register(static_cast<ArvFakeCamera*>(fake), address, value);
}

}  // namespace blurmatch::hwsim::fake_registers
