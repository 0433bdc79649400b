"""The emulated drives' SDO server: canopen's, with CiA 301's expedited download without a size indication.

CiA 301 (7.2.4.3.3): an expedited initiate download with e = 1, s = 0 carries the data in bytes 4-7 with
the count unspecified; the server takes as many bytes as the object has. canopen's server passes all four
bytes on, which a length check refuses for an 8- or 16-bit object; here such a request is handed on
with the object's size indicated. Runs on the emulator's thread; not real-time.
"""

from __future__ import annotations

import canopen
from canopen.objectdictionary.datatypes import NUMBER_TYPES
from canopen.sdo.constants import EXPEDITED, SIZE_SPECIFIED
from canopen.sdo.exceptions import SdoAbortedError


class DriveSdoServer(canopen.sdo.SdoServer):
    """``canopen.sdo.SdoServer`` on a ``DriveDictionary`` (its ``_find`` gives an object's variable)."""

    def init_download(self, request: bytes | bytearray) -> None:
        command = request[0]
        if command & EXPEDITED and not command & SIZE_SPECIFIED:
            index = int.from_bytes(request[1:3], "little")
            try:
                var = self._node._find(index, request[3])
            except SdoAbortedError:
                var = None  # the server's own call aborts with the code
            if var is not None and var.data_type in NUMBER_TYPES and 8 <= len(var) <= 32:
                size = len(var) // 8
                request = bytes([command | SIZE_SPECIFIED | (4 - size) << 2]) + bytes(request[1:])
        super().init_download(request)
