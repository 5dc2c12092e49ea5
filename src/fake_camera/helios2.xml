<?xml version="1.0" encoding="utf-8"?>
<!-- oresight's stand-in for the HTP003S-001: the features oresight sets and reads,
     at the register addresses Aravis' fake GigE Vision camera serves
     (src/fake_camera/mod.rs writes the read-only values at start). -->
<RegisterDescription ModelName="HTP003S-001" VendorName="oresight"
  StandardNameSpace="None" SchemaMajorVersion="1" SchemaMinorVersion="0" SchemaSubMinorVersion="1"
  MajorVersion="1" MinorVersion="0" SubMinorVersion="0" ToolTip="oresight fake HTP003S-001"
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
    <pFeature>Scan3dOperatingMode</pFeature>
    <pFeature>Scan3dCoordinateSelector</pFeature>
    <pFeature>Scan3dCoordinateScale</pFeature>
    <pFeature>Scan3dCoordinateOffset</pFeature>
    <pFeature>Scan3dInvalidDataValue</pFeature>
    <pFeature>CalibFocalLengthX</pFeature>
    <pFeature>CalibFocalLengthY</pFeature>
    <pFeature>CalibOpticalCenterX</pFeature>
    <pFeature>CalibOpticalCenterY</pFeature>
    <pFeature>CalibLensDistortionValueSelector</pFeature>
    <pFeature>CalibLensDistortionValue</pFeature>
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
    <EnumEntry Name="Coord3D_ABCY16"><Value>2185233411</Value></EnumEntry>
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
  <IntReg Name="Scan3dOperatingModeRegister">
    <Address>0x1100</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="Scan3dOperatingMode">
    <EnumEntry Name="Distance1250mmSingleFreq"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Distance3000mmSingleFreq"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Distance4000mmSingleFreq"><Value>2</Value></EnumEntry>
    <EnumEntry Name="Distance5000mmMultiFreq"><Value>3</Value></EnumEntry>
    <EnumEntry Name="Distance6000mmSingleFreq"><Value>4</Value></EnumEntry>
    <EnumEntry Name="Distance8300mmMultiFreq"><Value>5</Value></EnumEntry>
    <pValue>Scan3dOperatingModeRegister</pValue>
  </Enumeration>
  <IntReg Name="Scan3dCoordinateSelectorRegister">
    <Address>0x1104</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="Scan3dCoordinateSelector">
    <EnumEntry Name="CoordinateA"><Value>0</Value></EnumEntry>
    <EnumEntry Name="CoordinateB"><Value>1</Value></EnumEntry>
    <EnumEntry Name="CoordinateC"><Value>2</Value></EnumEntry>
    <pValue>Scan3dCoordinateSelectorRegister</pValue>
  </Enumeration>
  <FloatReg Name="Scan3dCoordinateScaleRegister">
    <Address>0x1110</Address>
    <pIndex Offset="4">Scan3dCoordinateSelectorRegister</pIndex>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="Scan3dCoordinateScale">
    <pValue>Scan3dCoordinateScaleRegister</pValue>
  </Float>
  <FloatReg Name="Scan3dCoordinateOffsetRegister">
    <Address>0x1120</Address>
    <pIndex Offset="4">Scan3dCoordinateSelectorRegister</pIndex>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="Scan3dCoordinateOffset">
    <pValue>Scan3dCoordinateOffsetRegister</pValue>
  </Float>
  <FloatReg Name="Scan3dInvalidDataValueRegister">
    <Address>0x1130</Address>
    <Length>4</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="Scan3dInvalidDataValue">
    <pValue>Scan3dInvalidDataValueRegister</pValue>
  </Float>
  <FloatReg Name="CalibFocalLengthXRegister">
    <Address>0x1200</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="CalibFocalLengthX">
    <pValue>CalibFocalLengthXRegister</pValue>
  </Float>
  <FloatReg Name="CalibFocalLengthYRegister">
    <Address>0x1208</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="CalibFocalLengthY">
    <pValue>CalibFocalLengthYRegister</pValue>
  </Float>
  <FloatReg Name="CalibOpticalCenterXRegister">
    <Address>0x1210</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="CalibOpticalCenterX">
    <pValue>CalibOpticalCenterXRegister</pValue>
  </Float>
  <FloatReg Name="CalibOpticalCenterYRegister">
    <Address>0x1218</Address>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="CalibOpticalCenterY">
    <pValue>CalibOpticalCenterYRegister</pValue>
  </Float>
  <IntReg Name="CalibLensDistortionValueSelectorRegister">
    <Address>0x1240</Address>
    <Length>4</Length>
    <AccessMode>RW</AccessMode>
    <pPort>Device</pPort>
    <Sign>Unsigned</Sign>
    <Endianess>BigEndian</Endianess>
  </IntReg>
  <Enumeration Name="CalibLensDistortionValueSelector">
    <EnumEntry Name="Value0"><Value>0</Value></EnumEntry>
    <EnumEntry Name="Value1"><Value>1</Value></EnumEntry>
    <EnumEntry Name="Value2"><Value>2</Value></EnumEntry>
    <EnumEntry Name="Value3"><Value>3</Value></EnumEntry>
    <EnumEntry Name="Value4"><Value>4</Value></EnumEntry>
    <pValue>CalibLensDistortionValueSelectorRegister</pValue>
  </Enumeration>
  <FloatReg Name="CalibLensDistortionValueRegister">
    <Address>0x1250</Address>
    <pIndex Offset="8">CalibLensDistortionValueSelectorRegister</pIndex>
    <Length>8</Length>
    <AccessMode>RO</AccessMode>
    <pPort>Device</pPort>
    <Endianess>BigEndian</Endianess>
  </FloatReg>
  <Float Name="CalibLensDistortionValue">
    <pValue>CalibLensDistortionValueRegister</pValue>
  </Float>
  <Port Name="Device"/>
</RegisterDescription>
