# hw_sim/camera: the simulated GigE Vision camera (our GVCP/GVSP device over
# Aravis' fake camera's register model, with our own GenICam XML) serving hw_sim's rendered frames; Line1 wired to the simulated
# trigger (wire/trigger_wire.h). With acquisition/aravis/, the only code with arv.h.
blurmatch_embed_text(SIM_CAMERA_XML_CPP kSimCameraXml ${CMAKE_CURRENT_SOURCE_DIR}/sim_camera.xml)
blurmatch_add_library(sim_camera
  SOURCES frame_source.cpp gv_device.cpp sim_camera.cpp ${SIM_CAMERA_XML_CPP}
  PUBLIC_DEPS blurmatch::config blurmatch::hw_sim opencv_core
  PRIVATE_DEPS blurmatch::wire PkgConfig::ARAVIS Threads::Threads)
