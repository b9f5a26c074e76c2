"""Encoder I/O: CANopen CiA 406 over python-can, Modbus RTU over pyserial. Knows no calibration."""
