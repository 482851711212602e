#!/usr/bin/python3
"""Drives fogrig-mock's rate table with pymodbus (an independent Modbus implementation, not
libmodbus), over TCP or RTU, using only the register map of docs/protocols.md §2. Exits 0 when every
check passes; prints one line per check. Usage:
    pymodbus_client.py tcp HOST PORT
    pymodbus_client.py rtu /path/to/pty
A pty has no parity bit: glibc reports EINVAL when pyserial asks for PARENB on one (the kernel
drops it), so the RTU link is opened 8N1 here; the bytes on the line are the same.
"""
import struct
import sys
import time

from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.framer.rtu_framer import ModbusRtuFramer

UNIT = 1
AXIS = 0x0100  # axis 1 blocks
REMOTE, ENABLE, GO = 1, 1, 2
AT_RATE = 1 << 2


def f32(regs):
    return struct.unpack(">f", struct.pack(">HH", regs[0], regs[1]))[0]


def words(value):
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        sys.exit(1)


def main():
    if sys.argv[1] == "tcp":
        client = ModbusTcpClient(sys.argv[2], port=int(sys.argv[3]), timeout=2)
    else:
        client = ModbusSerialClient(port=sys.argv[2], framer=ModbusRtuFramer, baudrate=115200,
                                    parity="N", stopbits=1, bytesize=8, timeout=2)
    check(client.connect(), "connect")
    glob = client.read_input_registers(0x0000, 8, slave=UNIT)
    check(not glob.isError(), "FC04 global telemetry")
    check(glob.registers[1] == 0x0100, "PROTOCOL_VERSION 0x0100")
    check(glob.registers[2] == 3, "AXIS_COUNT 3")
    check(glob.registers[0] & (1 << 6) != 0, "SYS_STATUS simulation bit")
    bad = client.read_holding_registers(0x0003, 1, slave=UNIT)
    check(bad.isError() and bad.exception_code == 2, "exception 02 outside the map")
    half = client.write_register(AXIS + 0x04, 0x4120, slave=UNIT)
    check(half.isError() and half.exception_code == 3, "exception 03 for half a float")
    check(not client.write_register(0x0000, REMOTE, slave=UNIT).isError(), "FC06 SYS_CONTROL remote")
    check(not client.write_register(AXIS, 0, slave=UNIT).isError(), "FC06 AXIS_CONTROL 0")
    check(not client.write_register(AXIS, ENABLE, slave=UNIT).isError(), "FC06 ENABLE")
    # MODE=RATE, DEMAND_POSITION=0, DEMAND_RATE=-25.0, DEMAND_ACCEL=100.0 in one FC16.
    demand = [3, 0, 0] + words(-25.0) + words(100.0)
    check(not client.write_registers(AXIS + 0x01, demand, slave=UNIT).isError(), "FC16 rate demand")
    back = client.read_holding_registers(AXIS + 0x01, 7, slave=UNIT)
    check(not back.isError() and back.registers == demand, "FC03 reads the demand back")
    check(not client.write_register(AXIS, ENABLE | GO, slave=UNIT).isError(), "FC06 GO")
    deadline = time.monotonic() + 10
    status = 0
    while time.monotonic() < deadline:
        tel = client.read_input_registers(AXIS, 26, slave=UNIT)
        check(not tel.isError(), "FC04 axis telemetry") if tel.isError() else None
        status = tel.registers[0]
        if status & AT_RATE:
            break
    check(status & AT_RATE != 0, "AT_RATE within 10 s")
    rate = f32(tel.registers[6:8])
    check(abs(rate + 25.0) < 0.01, "RATE %.5f deg/s" % rate)
    check(tel.registers[0x0D] == 0, "REJECT_CODE 0")
    client.close()
    print("ALL OK", flush=True)


if __name__ == "__main__":
    main()
