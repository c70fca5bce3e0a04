"""The serial link to the rig microcontroller: a tty in raw mode through os/termios.

No pyserial: ``os.open`` + ``termios`` give everything the bridge needs (raw
8N1, the baud rate, non-blocking I/O, flushing). A USB CDC device (the Arduino
Due's native port) ignores the baud rate; a UART adapter needs it.

Link loss is reported as :class:`LinkLost` with the reason: the tty returned
EOF or EIO (USB unplugged, pty master closed), the device node vanished or was
replaced (a re-plug under the same name is a new device), or it cannot be opened.
"""
from __future__ import annotations

import errno
import os
import select
import termios
import time

BAUD_RATES = {
    9600: termios.B9600, 19200: termios.B19200, 38400: termios.B38400, 57600: termios.B57600,
    115200: termios.B115200, 230400: termios.B230400, 460800: termios.B460800,
    500000: termios.B500000, 576000: termios.B576000, 921600: termios.B921600,
    1000000: termios.B1000000, 1152000: termios.B1152000, 1500000: termios.B1500000,
    2000000: termios.B2000000,
}


class LinkLost(ConnectionError):
    """The device is gone or unusable; ``str()`` says why, for the operator."""


def make_raw(fd: int, baud: int | None = None) -> None:
    """Put a tty in raw 8N1 mode (cfmakeraw), no flow control, optionally at ``baud``.

    Parameters
    ----------
    fd : int
        File descriptor of the open tty.
    baud : int or None, optional
        Line speed [baud], a key of :data:`BAUD_RATES`; None leaves the speed as it is.

    Raises
    ------
    ValueError
        When ``baud`` is not in :data:`BAUD_RATES`.
    """
    attrs = termios.tcgetattr(fd)
    iflag, oflag, cflag, lflag, ispeed, ospeed, cc = attrs
    iflag &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP | termios.INLCR
               | termios.IGNCR | termios.ICRNL | termios.IXON | termios.IXOFF | termios.IXANY)
    oflag &= ~termios.OPOST
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | getattr(termios, "CRTSCTS", 0))
    cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
    cc = list(cc)
    cc[termios.VMIN] = 0
    cc[termios.VTIME] = 0
    if baud is not None:
        if baud not in BAUD_RATES:
            raise ValueError(f"baud rate {baud} not supported; use one of {', '.join(map(str, BAUD_RATES))}")
        ispeed = ospeed = BAUD_RATES[baud]
    termios.tcsetattr(fd, termios.TCSANOW, [iflag, oflag, cflag, lflag, ispeed, ospeed, cc])


class SerialLink:
    """One open tty. Not thread-safe for concurrent writes (the caller holds a lock)."""

    FINISH_FRAME_S = 0.01
    """Longest wait for room to finish a frame whose first bytes went out [s]."""

    def __init__(self, path: str, baud: int):
        self.path = path
        self.baud = baud
        self.fd: int | None = None
        self.bytes_written = 0
        self.write_drops = 0

    @property
    def is_open(self) -> bool:
        return self.fd is not None

    def open(self) -> None:
        """Open the tty, raw, flush stale input. Raises LinkLost with the reason."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkLost(f"cannot open {self.path}: {exc.strerror or exc}") from None
        try:
            make_raw(fd, self.baud)
            termios.tcflush(fd, termios.TCIOFLUSH)
            os.fstat(fd)  # a descriptor fstat cannot answer is no device check_present could verify
        except (OSError, termios.error) as exc:
            os.close(fd)
            raise LinkLost(f"{self.path} is not a usable tty: {exc}") from None
        self.fd = fd

    def close(self) -> None:
        """Close the tty if open (errors ignored); afterwards :attr:`is_open` is False."""
        if self.fd is not None:
            try:
                os.close(self.fd)
            except OSError:
                pass
        self.fd = None

    def read(self, timeout_s: float, max_bytes: int = 65536) -> bytes:
        """Bytes available within ``timeout_s`` (b"" when none). Raises LinkLost.

        Parameters
        ----------
        timeout_s : float
            Longest wait for data [s] (0: poll).
        max_bytes : int, optional
            Most bytes returned by one call [bytes].

        Returns
        -------
        bytes
            What was read, b"" when nothing arrived within the timeout.

        Raises
        ------
        LinkLost
            When the link is not open, select or read fails, or the tty reports end of file.
        """
        fd = self._require()
        try:
            ready, _, _ = select.select([fd], [], [], timeout_s)
        except (OSError, ValueError) as exc:
            raise LinkLost(f"{self.path}: select failed: {exc}") from None
        if not ready:
            return b""
        try:
            data = os.read(fd, max_bytes)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:
                raise LinkLost(f"{self.path}: I/O error (device unplugged?)") from None
            raise LinkLost(f"{self.path}: read failed: {exc.strerror or exc}") from None
        if not data:
            raise LinkLost(f"{self.path}: end of file (device closed the link)")
        return data

    def write(self, data: bytes) -> bool:
        """Write one frame whole or not at all; False (counted) when the tty buffer is full.

        Parameters
        ----------
        data : bytes
            One encoded frame.

        Returns
        -------
        bool
            True when written whole (a short write is completed); False, counted in ``write_drops``,
            when the tty buffer was full and nothing was written.

        Raises
        ------
        LinkLost
            When the link is not open, a write fails, or a started frame cannot be finished
            within :attr:`FINISH_FRAME_S`.
        """
        fd = self._require()
        try:
            n = os.write(fd, data)
        except BlockingIOError:
            self.write_drops += 1
            return False
        except OSError as exc:
            raise LinkLost(f"{self.path}: write failed: {exc.strerror or exc}") from None
        self.bytes_written += n
        if n < len(data):
            self._finish(fd, data[n:])
        return True

    def _finish(self, fd: int, rest: bytes) -> None:
        # rare on a tty: finish the frame (a cut one would desynchronise the device's decoder),
        # waiting for room a bounded time
        deadline = time.monotonic() + self.FINISH_FRAME_S
        while rest:
            if time.monotonic() > deadline:
                raise LinkLost(f"{self.path}: write stalled mid-frame ({len(rest)} bytes unsent after "
                               f"{self.FINISH_FRAME_S * 1e3:.0f} ms)")
            try:
                select.select([], [fd], [], 0.01)
                k = os.write(fd, rest)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise LinkLost(f"{self.path}: write failed: {exc.strerror or exc}") from None
            rest = rest[k:]
            self.bytes_written += k

    def check_present(self) -> None:
        """Raise LinkLost if the device node vanished or now names another device."""
        try:
            st = os.stat(self.path)
        except OSError:
            raise LinkLost(f"{self.path} disappeared (device unplugged)") from None
        fd = self._require()
        try:
            fst = os.fstat(fd)
        except OSError as exc:
            raise LinkLost(f"{self.path}: {exc.strerror or exc}") from None
        if (st.st_rdev, st.st_ino) != (fst.st_rdev, fst.st_ino):
            raise LinkLost(f"{self.path} now names another device (re-plugged); reopening")

    def _require(self) -> int:
        if self.fd is None:
            raise LinkLost(f"{self.path} is not open")
        return self.fd
