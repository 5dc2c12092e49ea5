<?xml version="1.0" encoding="utf-8"?>
<!-- oresight's stand-in for the TRI032S-CC: the features oresight sets and reads,
     at the register addresses Aravis' fake GigE Vision camera serves
     (src/fake_camera/mod.rs writes the read-only values at start). -->
<RegisterDescription ModelName="TRI032S-CC" VendorName="oresight"
  StandardNameSpace="None" SchemaMajorVersion="1" SchemaMinorVersion="0" SchemaSubMinorVersion="1"
  MajorVersion="1" MinorVersion="0" SubMinorVersion="0" ToolTip="oresight fake TRI032S-CC"
  ProductGuid="0" VersionGuid="0"
  xmlns="http://www.genicam.org/GenApi/Version_1_0"
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:schemaLocation="http://www.genicam.org/GenApi/Version_1_0 GenApiSchema.xsd">
  <Category Name="Root">
    <pFeature>DeviceVendorName</pFeature>
    <pFeature>DeviceModelName</pFeature>
    <pFeature>DeviceSerialNumber</pFeature>
    <pFeature>DeviceVersion</pFeature>
    <pFeature>SensorWidth</pFeature>
    <pFeature>SensorHeight</pFeature>
    <pFeature>Width</pFeature>
    <pFeature>Height</pFeature>
    <pFeature>OffsetX</pFeature>
    <pFeature>OffsetY</pFeature>
    <pFeature>PixelFormat</pFeature>
    <pFeature>PayloadSize</pFeature>
    <pFeature>AcquisitionMode</pFeature>
    <pFeature>AcquisitionStart</pFeature>
    <pFeature>AcquisitionStop</pFeature>
    <pFeature>AcquisitionFrameRateEnable</pFeature>
    <pFeature>AcquisitionFrameRate</pFeature>
    <pFeature>ExposureTime</pFeature>
    <pFeature>GevSCPSPacketSize</pFeature>
    <pFeature>GevSCPD</pFeature>
    <pFeature>PtpEnable</pFeature>
    <pFeature>PtpStatus</pFeature>
    <pFeature>Gain</pFeature>
  </Category>
  <StringReg Name="DeviceVendorName">
    <Address>0x48</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceModelName">
    <Address>0x68</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceVersion">
    <Address>0x88</Address>
    <Length>32</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <StringReg Name="DeviceSerialNumber">
    <Address>0xd8</Address>
    <Length>16</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
  </StringReg>
  <IntReg Name="SensorHeightRegister">
    <Address>0x118</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="SensorHeight">
    <pValue>SensorHeightRegister</pValue>
  </Integer>
  <IntReg Name="SensorWidthRegister">
    <Address>0x11c</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="SensorWidth">
    <pValue>SensorWidthRegister</pValue>
  </Integer>
  <IntReg Name="WidthRegister">
    <Address>0x100</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="Width">
    <pValue>WidthRegister</pValue>
    <Min>1</Min>
    <pMax>SensorWidth</pMax>
  </Integer>
  <IntReg Name="HeightRegister">
    <Address>0x104</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="Height">
    <pValue>HeightRegister</pValue>
    <Min>1</Min>
    <pMax>SensorHeight</pMax>
  </Integer>
  <IntReg Name="OffsetXRegister">
    <Address>0x130</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="OffsetX">
    <pValue>OffsetXRegister</pValue>
    <Min>0</Min>
    <pMax>SensorWidth</pMax>
  </Integer>
  <IntReg Name="OffsetYRegister">
    <Address>0x134</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="OffsetY">
    <pValue>OffsetYRegister</pValue>
    <Min>0</Min>
    <pMax>SensorHeight</pMax>
  </Integer>
  <IntReg Name="PixelFormatRegister">
    <Address>0x128</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="PixelFormat">
    <EnumEntry Name="BayerRG8"><Value>17301513</Value></EnumEntry>
    <EnumEntry Name="RGB8"><Value>35127316</Value></EnumEntry>
    <pValue>PixelFormatRegister</pValue>
  </Enumeration>
  <IntSwissKnife Name="PayloadSize">
    <pVariable Name="W">Width</pVariable>
    <pVariable Name="H">Height</pVariable>
    <pVariable Name="PF">PixelFormatRegister</pVariable>
    <Formula>W * H * ((PF&gt;&gt;16)&amp;0xFF) / 8</Formula>
  </IntSwissKnife>
  <IntReg Name="AcquisitionModeRegister">
    <Address>0x12c</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="AcquisitionMode">
    <EnumEntry Name="Continuous"><Value>1</Value></EnumEntry>
    <EnumEntry Name="SingleFrame"><Value>2</Value></EnumEntry>
    <EnumEntry Name="MultiFrame"><Value>3</Value></EnumEntry>
    <pValue>AcquisitionModeRegister</pValue>
  </Enumeration>
  <IntReg Name="AcquisitionCommandRegister">
    <Address>0x124</Address>
    <Length>4</Length>
    <AccessMode>WO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Command Name="AcquisitionStart">
    <pValue>AcquisitionCommandRegister</pValue>
    <CommandValue>1</CommandValue>
  </Command>
  <Command Name="AcquisitionStop">
    <pValue>AcquisitionCommandRegister</pValue>
    <CommandValue>0</CommandValue>
  </Command>
  <IntReg Name="AcquisitionFrameRateEnableRegister">
    <Address>0x1000</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Boolean Name="AcquisitionFrameRateEnable">
    <pValue>AcquisitionFrameRateEnableRegister</pValue>
    <OnValue>1</OnValue>
    <OffValue>0</OffValue>
  </Boolean>
  <IntReg Name="AcquisitionFramePeriodRegister">
    <Address>0x138</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Float Name="AcquisitionFrameRate">
    <pValue>AcquisitionFrameRateConverter</pValue>
    <Min>0.1</Min>
    <Max>100.0</Max>
  </Float>
  <Converter Name="AcquisitionFrameRateConverter">
    <FormulaTo>(1000000 / FROM)</FormulaTo>
    <FormulaFrom>(1000000 / TO)</FormulaFrom>
    <pValue>AcquisitionFramePeriodRegister</pValue>
  </Converter>
  <IntReg Name="ExposureTimeRegister">
    <Address>0x120</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Float Name="ExposureTime">
    <pValue>ExposureTimeConverter</pValue>
    <Min>10.0</Min>
    <Max>1000000.0</Max>
  </Float>
  <Converter Name="ExposureTimeConverter">
    <FormulaTo>FROM</FormulaTo>
    <FormulaFrom>TO</FormulaFrom>
    <pValue>ExposureTimeRegister</pValue>
  </Converter>
  <IntReg Name="GevSCPSPacketSizeRegister">
    <Address>0xd04</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="GevSCPSPacketSize">
    <pValue>GevSCPSPacketSizeRegister</pValue>
    <Min>576</Min>
    <Max>65000</Max>
  </Integer>
  <IntReg Name="GevSCPDRegister">
    <Address>0xd08</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Integer Name="GevSCPD">
    <pValue>GevSCPDRegister</pValue>
    <Min>0</Min>
    <Max>1000000</Max>
  </Integer>
  <IntReg Name="PtpEnableRegister">
    <Address>0x1004</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Boolean Name="PtpEnable">
    <pValue>PtpEnableRegister</pValue>
    <OnValue>1</OnValue>
    <OffValue>0</OffValue>
  </Boolean>
  <IntReg Name="PtpStatusRegister">
    <Address>0x1008</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="PtpStatus">
    <EnumEntry Name="Disabled"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Initializing"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Faulty"><Value>2</Value></EnumEntry>
    <EnumEntry Name="Listening"><Value>3</Value></EnumEntry>
    <EnumEntry Name="PreMaster"><Value>4</Value></EnumEntry>
    <EnumEntry Name="Master"><Value>5</Value></EnumEntry>
    <EnumEntry Name="Passive"><Value>6</Value></EnumEntry>
    <EnumEntry Name="Uncalibrated"><Value>7</Value></EnumEntry>
    <EnumEntry Name="Slave"><Value>8</Value></EnumEntry>
    <pValue>PtpStatusRegister</pValue>
  </Enumeration>
  <FloatReg Name="GainRegister">
    <Address>0x1010</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="Gain">
    <pValue>GainRegister</pValue>
    <Min>0.0</Min>
    <Max>48.0</Max>
  </Float>
  <Port Name="Device"/>
</RegisterDescription>
