<?xml version="1.0" encoding="utf-8"?>
<!-- blurmatch's simulated GigE Vision camera (hw_sim/camera): SFNC names, served
     through Aravis' fake GV camera. Registers 0x100-0x3ff are the ones Aravis'
     fake camera engine reads (width, height, pixel format, exposure, gain,
     trigger mode, frame period); 0x400 and up are ours: the TriggerSource a user
     sees and the TriggerSoftware command, applied by the simulated camera's
     trigger thread (the engine itself is always in its software-trigger mode). -->
<RegisterDescription ModelName="SimCam" VendorName="Blurmatch" StandardNameSpace="None"
  SchemaMajorVersion="1" SchemaMinorVersion="0" SchemaSubMinorVersion="1"
  MajorVersion="1" MinorVersion="0" SubMinorVersion="0" ToolTip="blurmatch simulated camera"
  ProductGuid="0" VersionGuid="0" xmlns="http://www.genicam.org/GenApi/Version_1_0"
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:schemaLocation="http://www.genicam.org/GenApi/Version_1_0 GenApiSchema.xsd">
  <Category Name="Root" NameSpace="Standard">
    <pFeature>DeviceControl</pFeature>
    <pFeature>ImageFormatControl</pFeature>
    <pFeature>AcquisitionControl</pFeature>
    <pFeature>AnalogControl</pFeature>
    <pFeature>TransportLayerControl</pFeature>
    <pFeature>ChunkDataControl</pFeature>
  </Category>
  <Category Name="DeviceControl" NameSpace="Standard">
    <pFeature>DeviceVendorName</pFeature>
    <pFeature>DeviceModelName</pFeature>
    <pFeature>DeviceManufacturerInfo</pFeature>
    <pFeature>DeviceVersion</pFeature>
    <pFeature>DeviceSerialNumber</pFeature>
    <pFeature>DeviceID</pFeature>
  </Category>
  <StringReg Name="DeviceVendorName" NameSpace="Standard">
    <Address>0x48</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceModelName" NameSpace="Standard">
    <Address>0x68</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceVersion" NameSpace="Standard">
    <Address>0x88</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceManufacturerInfo" NameSpace="Standard">
    <Address>0xa8</Address>
    <Length>48</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceSerialNumber" NameSpace="Standard">
    <Address>0xd8</Address>
    <Length>16</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceID" NameSpace="Standard">
    <Address>0xd8</Address>
    <Length>16</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <Category Name="ImageFormatControl" NameSpace="Standard">
    <pFeature>SensorWidth</pFeature>
    <pFeature>SensorHeight</pFeature>
    <pFeature>Width</pFeature>
    <pFeature>Height</pFeature>
    <pFeature>OffsetX</pFeature>
    <pFeature>OffsetY</pFeature>
    <pFeature>PixelFormat</pFeature>
  </Category>
  <Integer Name="SensorWidth" NameSpace="Standard">
    <pValue>SensorWidthRegister</pValue>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="SensorWidthRegister" NameSpace="Custom">
    <Address>0x11c</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="SensorHeight" NameSpace="Standard">
    <pValue>SensorHeightRegister</pValue>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="SensorHeightRegister" NameSpace="Custom">
    <Address>0x118</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="Width" NameSpace="Standard">
    <pValue>WidthRegister</pValue>
    <Min>1</Min>
    <pMax>SensorWidth</pMax>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="WidthRegister" NameSpace="Custom">
    <Address>0x100</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="Height" NameSpace="Standard">
    <pValue>HeightRegister</pValue>
    <Min>1</Min>
    <pMax>SensorHeight</pMax>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="HeightRegister" NameSpace="Custom">
    <Address>0x104</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="OffsetX" NameSpace="Standard">
    <pValue>OffsetXRegister</pValue>
    <Min>0</Min>
    <pMax>SensorWidth</pMax>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="OffsetXRegister" NameSpace="Custom">
    <Address>0x130</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="OffsetY" NameSpace="Standard">
    <pValue>OffsetYRegister</pValue>
    <Min>0</Min>
    <pMax>SensorHeight</pMax>
    <Inc>1</Inc>
  </Integer>
  <IntReg Name="OffsetYRegister" NameSpace="Custom">
    <Address>0x134</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="PixelFormat" NameSpace="Standard">
    <EnumEntry Name="Mono8" NameSpace="Standard"><Value>17301505</Value></EnumEntry>
    <EnumEntry Name="Mono16" NameSpace="Standard"><Value>17825799</Value></EnumEntry>
    <!-- Colour, from the grey render (a neutral scene: every channel the same). -->
    <EnumEntry Name="BayerGR8" NameSpace="Standard"><Value>17301512</Value></EnumEntry>
    <EnumEntry Name="BayerRG8" NameSpace="Standard"><Value>17301513</Value></EnumEntry>
    <EnumEntry Name="BayerGB8" NameSpace="Standard"><Value>17301514</Value></EnumEntry>
    <EnumEntry Name="BayerBG8" NameSpace="Standard"><Value>17301515</Value></EnumEntry>
    <EnumEntry Name="BayerGR10" NameSpace="Standard"><Value>17825804</Value></EnumEntry>
    <EnumEntry Name="BayerRG10" NameSpace="Standard"><Value>17825805</Value></EnumEntry>
    <EnumEntry Name="BayerGB10" NameSpace="Standard"><Value>17825806</Value></EnumEntry>
    <EnumEntry Name="BayerBG10" NameSpace="Standard"><Value>17825807</Value></EnumEntry>
    <EnumEntry Name="BayerGR12" NameSpace="Standard"><Value>17825808</Value></EnumEntry>
    <EnumEntry Name="BayerRG12" NameSpace="Standard"><Value>17825809</Value></EnumEntry>
    <EnumEntry Name="BayerGB12" NameSpace="Standard"><Value>17825810</Value></EnumEntry>
    <EnumEntry Name="BayerBG12" NameSpace="Standard"><Value>17825811</Value></EnumEntry>
    <EnumEntry Name="BayerGR16" NameSpace="Standard"><Value>17825838</Value></EnumEntry>
    <EnumEntry Name="BayerRG16" NameSpace="Standard"><Value>17825839</Value></EnumEntry>
    <EnumEntry Name="BayerGB16" NameSpace="Standard"><Value>17825840</Value></EnumEntry>
    <EnumEntry Name="BayerBG16" NameSpace="Standard"><Value>17825841</Value></EnumEntry>
    <EnumEntry Name="RGB8" NameSpace="Standard"><Value>35127316</Value></EnumEntry>
    <pValue>PixelFormatRegister</pValue>
  </Enumeration>
  <IntReg Name="PixelFormatRegister" NameSpace="Custom">
    <Address>0x128</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Category Name="AcquisitionControl" NameSpace="Standard">
    <pFeature>AcquisitionMode</pFeature>
    <pFeature>AcquisitionStart</pFeature>
    <pFeature>AcquisitionStop</pFeature>
    <pFeature>AcquisitionFrameRate</pFeature>
    <pFeature>TriggerSelector</pFeature>
    <pFeature>TriggerMode</pFeature>
    <pFeature>TriggerSource</pFeature>
    <pFeature>TriggerActivation</pFeature>
    <pFeature>TriggerSoftware</pFeature>
    <pFeature>ExposureMode</pFeature>
    <pFeature>ExposureTime</pFeature>
  </Category>
  <Command Name="AcquisitionStart" NameSpace="Standard">
    <pValue>AcquisitionCommandRegister</pValue>
    <CommandValue>1</CommandValue>
  </Command>
  <Command Name="AcquisitionStop" NameSpace="Standard">
    <pValue>AcquisitionCommandRegister</pValue>
    <CommandValue>0</CommandValue>
  </Command>
  <IntReg Name="AcquisitionCommandRegister" NameSpace="Custom">
    <Address>0x124</Address>
    <Length>4</Length>
    <AccessMode>WO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="AcquisitionMode" NameSpace="Standard">
    <EnumEntry Name="Continuous" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <EnumEntry Name="SingleFrame" NameSpace="Standard"><Value>2</Value></EnumEntry>
    <EnumEntry Name="MultiFrame" NameSpace="Standard"><Value>3</Value></EnumEntry>
    <pValue>AcquisitionModeRegister</pValue>
  </Enumeration>
  <IntReg Name="AcquisitionModeRegister" NameSpace="Custom">
    <Address>0x12c</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Float Name="AcquisitionFrameRate" NameSpace="Standard">
    <Description>Free-run frame rate, frames per second.</Description>
    <pValue>AcquisitionFrameRateConverter</pValue>
    <Min>0.1</Min>
    <Max>1000</Max>
    <Unit>Hz</Unit>
  </Float>
  <Converter Name="AcquisitionFrameRateConverter" NameSpace="Custom">
    <FormulaTo>(1000000 / FROM)</FormulaTo>
    <FormulaFrom>(1000000 / TO)</FormulaFrom>
    <pValue>AcquisitionFramePeriodRegister</pValue>
  </Converter>
  <IntReg Name="AcquisitionFramePeriodRegister" NameSpace="Custom">
    <Address>0x138</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="TriggerSelector" NameSpace="Standard">
    <EnumEntry Name="FrameStart" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <pValue>TriggerSelectorInteger</pValue>
  </Enumeration>
  <Integer Name="TriggerSelectorInteger" NameSpace="Custom">
    <Value>0</Value>
  </Integer>
  <Enumeration Name="TriggerMode" NameSpace="Standard">
    <EnumEntry Name="Off" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <EnumEntry Name="On" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <pValue>TriggerModeRegister</pValue>
  </Enumeration>
  <IntReg Name="TriggerModeRegister" NameSpace="Custom">
    <Address>0x300</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="TriggerSource" NameSpace="Standard">
    <EnumEntry Name="Line1" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Software" NameSpace="Standard"><Value>2</Value></EnumEntry>
    <pValue>TriggerSourceRegister</pValue>
  </Enumeration>
  <IntReg Name="TriggerSourceRegister" NameSpace="Custom">
    <Address>0x400</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="TriggerActivation" NameSpace="Standard">
    <EnumEntry Name="RisingEdge" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <EnumEntry Name="FallingEdge" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <pValue>TriggerActivationRegister</pValue>
  </Enumeration>
  <IntReg Name="TriggerActivationRegister" NameSpace="Custom">
    <Address>0x308</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Command Name="TriggerSoftware" NameSpace="Standard">
    <Description>Generates a trigger when TriggerSource is Software.</Description>
    <pValue>TriggerSoftwareRegister</pValue>
    <CommandValue>1</CommandValue>
  </Command>
  <IntReg Name="TriggerSoftwareRegister" NameSpace="Custom">
    <Address>0x404</Address>
    <Length>4</Length>
    <AccessMode>WO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="ExposureMode" NameSpace="Standard">
    <EnumEntry Name="Timed" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <pValue>ExposureModeInteger</pValue>
  </Enumeration>
  <Integer Name="ExposureModeInteger" NameSpace="Custom">
    <Value>1</Value>
  </Integer>
  <Float Name="ExposureTime" NameSpace="Standard">
    <Description>Exposure time, microseconds.</Description>
    <pValue>ExposureTimeConverter</pValue>
    <Min>10</Min>
    <Max>1000000</Max>
    <Unit>us</Unit>
  </Float>
  <Converter Name="ExposureTimeConverter" NameSpace="Custom">
    <FormulaTo>FROM</FormulaTo>
    <FormulaFrom>TO</FormulaFrom>
    <pValue>ExposureTimeRegister</pValue>
  </Converter>
  <IntReg Name="ExposureTimeRegister" NameSpace="Custom">
    <Address>0x120</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Category Name="AnalogControl" NameSpace="Standard">
    <pFeature>GainSelector</pFeature>
    <pFeature>Gain</pFeature>
    <pFeature>BalanceRatioSelector</pFeature>
    <pFeature>BalanceRatio</pFeature>
  </Category>
  <!-- White balance (SFNC): the gain of each colour channel relative to green,
       read only; 1 for all three (the render is neutral). -->
  <Enumeration Name="BalanceRatioSelector" NameSpace="Standard">
    <EnumEntry Name="Red" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Green" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Blue" NameSpace="Standard"><Value>2</Value></EnumEntry>
    <pValue>BalanceRatioSelectorRegister</pValue>
  </Enumeration>
  <IntReg Name="BalanceRatioSelectorRegister" NameSpace="Custom">
    <Address>0x8200</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <FloatReg Name="BalanceRatio" NameSpace="Standard">
    <Address>0x8210</Address>
    <pIndex Offset="4">BalanceRatioSelectorRegister</pIndex>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Enumeration Name="GainSelector" NameSpace="Standard">
    <EnumEntry Name="All" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <pValue>GainSelectorInteger</pValue>
  </Enumeration>
  <Integer Name="GainSelectorInteger" NameSpace="Custom">
    <Value>0</Value>
  </Integer>
  <Float Name="Gain" NameSpace="Standard">
    <Description>Gain, dB (register in 0.01 dB).</Description>
    <pValue>GainConverter</pValue>
    <Min>0</Min>
    <Max>24</Max>
    <Unit>dB</Unit>
  </Float>
  <Converter Name="GainConverter" NameSpace="Custom">
    <FormulaTo>(FROM * 100)</FormulaTo>
    <FormulaFrom>(TO / 100)</FormulaFrom>
    <pValue>GainRegister</pValue>
  </Converter>
  <IntReg Name="GainRegister" NameSpace="Custom">
    <Address>0x110</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Category Name="TransportLayerControl" NameSpace="Standard">
    <pFeature>PayloadSize</pFeature>
    <pFeature>GevIEEE1588</pFeature>
    <pFeature>GevIEEE1588Status</pFeature>
  </Category>
  <IntSwissKnife Name="PayloadSize" NameSpace="Standard">
    <pVariable Name="WIDTH">Width</pVariable>
    <pVariable Name="HEIGHT">Height</pVariable>
    <pVariable Name="PIXELFORMAT">PixelFormat</pVariable>
    <pVariable Name="CHUNKS">ChunkModeActiveRegister</pVariable>
    <Formula>WIDTH * HEIGHT * ((PIXELFORMAT&gt;&gt;16)&amp;0xFF) / 8 + 64 * CHUNKS</Formula>
  </IntSwissKnife>
  <!-- IEEE 1588 (PTP): alone on its link the camera's clock is the master
       (its time is the host's); the status follows the enable. -->
  <Boolean Name="GevIEEE1588" NameSpace="Standard">
    <Description>IEEE 1588 (PTP) clock synchronisation.</Description>
    <pValue>GevIEEE1588Register</pValue>
  </Boolean>
  <IntReg Name="GevIEEE1588Register" NameSpace="Custom">
    <Address>0x8100</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="GevIEEE1588Status" NameSpace="Standard">
    <EnumEntry Name="Disabled" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Listening" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Master" NameSpace="Standard"><Value>2</Value></EnumEntry>
    <EnumEntry Name="Slave" NameSpace="Standard"><Value>3</Value></EnumEntry>
    <pValue>GevIEEE1588StatusRegister</pValue>
  </Enumeration>
  <IntReg Name="GevIEEE1588StatusRegister" NameSpace="Custom">
    <Address>0x8104</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Cachable>NoCache</Cachable>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="TLParamsLocked">
    <Visibility>Invisible</Visibility>
    <Value>0</Value>
    <Min>0</Min>
    <Max>1</Max>
  </Integer>
  <!-- Chunk data (SFNC ChunkDataControl): after the image, each enabled chunk's
       data, then its id and length (big-endian); at most 60 bytes in all. -->
  <Category Name="ChunkDataControl" NameSpace="Standard">
    <pFeature>ChunkModeActive</pFeature>
    <pFeature>ChunkSelector</pFeature>
    <pFeature>ChunkEnable</pFeature>
    <pFeature>ChunkExposureTime</pFeature>
    <pFeature>ChunkTimestamp</pFeature>
    <pFeature>ChunkFrameID</pFeature>
    <pFeature>ChunkGain</pFeature>
  </Category>
  <Boolean Name="ChunkModeActive" NameSpace="Standard">
    <Description>Frames carry chunk data.</Description>
    <pValue>ChunkModeActiveRegister</pValue>
  </Boolean>
  <IntReg Name="ChunkModeActiveRegister" NameSpace="Custom">
    <Address>0x8000</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="ChunkSelector" NameSpace="Standard">
    <EnumEntry Name="ExposureTime" NameSpace="Standard"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Timestamp" NameSpace="Standard"><Value>1</Value></EnumEntry>
    <EnumEntry Name="FrameID" NameSpace="Standard"><Value>2</Value></EnumEntry>
    <EnumEntry Name="Gain" NameSpace="Standard"><Value>3</Value></EnumEntry>
    <pValue>ChunkSelectorRegister</pValue>
  </Enumeration>
  <IntReg Name="ChunkSelectorRegister" NameSpace="Custom">
    <Address>0x8004</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Boolean Name="ChunkEnable" NameSpace="Standard">
    <Description>The selected chunk is sent.</Description>
    <pValue>ChunkEnableRegister</pValue>
  </Boolean>
  <IntReg Name="ChunkEnableRegister" NameSpace="Custom">
    <Address>0x8010</Address>
    <pIndex Offset="4">ChunkSelectorRegister</pIndex>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <FloatReg Name="ChunkExposureTime" NameSpace="Standard">
    <Description>The frame's exposure time, microseconds.</Description>
    <Address>0</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>ChunkPortExposureTime</pPort>
    <Cachable>NoCache</Cachable>
    <Unit>us</Unit>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Port Name="ChunkPortExposureTime" NameSpace="Custom"><ChunkID>1001</ChunkID></Port>
  <IntReg Name="ChunkTimestamp" NameSpace="Standard">
    <Description>The frame's start of exposure, device ticks (1 ns).</Description>
    <Address>0</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>ChunkPortTimestamp</pPort>
    <Cachable>NoCache</Cachable>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Port Name="ChunkPortTimestamp" NameSpace="Custom"><ChunkID>1002</ChunkID></Port>
  <IntReg Name="ChunkFrameID" NameSpace="Standard">
    <Description>The frame's counter since the camera started (1 first).</Description>
    <Address>0</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>ChunkPortFrameID</pPort>
    <Cachable>NoCache</Cachable>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Port Name="ChunkPortFrameID" NameSpace="Custom"><ChunkID>1003</ChunkID></Port>
  <FloatReg Name="ChunkGain" NameSpace="Standard">
    <Description>The frame's gain, dB.</Description>
    <Address>0</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>ChunkPortGain</pPort>
    <Cachable>NoCache</Cachable>
    <Unit>dB</Unit>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Port Name="ChunkPortGain" NameSpace="Custom"><ChunkID>1004</ChunkID></Port>
  <Port Name="Device" NameSpace="Standard">
  </Port>
</RegisterDescription>
