// Camera discovery through Aravis. With gpio/gpio_probe.cpp, the only files of
// acquisition/ that see a vendor API; arv.h stays inside acquisition/aravis/.
#include "acquisition/discovery.h"

#include <arv.h>

#include <string>

#include "acquisition/aravis/feature_setter.h"
#include "config/log.h"

namespace blurmatch::acquisition {

using aravis::orEmpty;

std::string aravisVersion() {
  return std::to_string(arv_get_major_version()) + "." + std::to_string(arv_get_minor_version()) + "." +
         std::to_string(arv_get_micro_version());
}

Expected<std::vector<CameraDescriptor>> listCameras(const DiscoveryOptions& options) {
  if (options.includeFake) arv_enable_interface("Fake");
  arv_update_device_list();
  std::vector<CameraDescriptor> cameras;
  unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    CameraDescriptor d;
    d.deviceId = orEmpty(arv_get_device_id(i));
    d.vendor = orEmpty(arv_get_device_vendor(i));
    d.model = orEmpty(arv_get_device_model(i));
    d.serial = orEmpty(arv_get_device_serial_nbr(i));
    d.address = orEmpty(arv_get_device_address(i));
    d.protocol = orEmpty(arv_get_device_protocol(i));
    d.interface = orEmpty(arv_get_device_protocol(i));
    BM_LOG(Acquisition, Debug) << "found camera " << d.deviceId << " at " << d.address << " (" << d.protocol << ")";
    cameras.push_back(std::move(d));
  }
  if (options.includeFake) arv_disable_interface("Fake");
  return cameras;
}

}  // namespace blurmatch::acquisition
