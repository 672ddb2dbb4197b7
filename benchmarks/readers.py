"""Raw ADC readers: median time to read one frame, per format, against a plain reference.

A frame of the RadarEyes horizontal preset (128 loops x 3 TX x 4 RX x 128 samples) is written
once per format into a temporary folder (a DCA1000 capture of 20 frames, memory-mapped); each
reader then decodes it into the complex64 cube ``(chirp_loop, tx, rx, sample)``. The reference
is the least any reader must do: ``numpy.fromfile`` of the same bytes plus one conversion to
complex64 in file order (no reordering). Run: ``.venv/bin/python benchmarks/readers.py``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _timing import median_time

from dreampcd.radar import RadarConfig
from dreampcd.radar.readers import open_capture, write_coloradar_frame, write_radareyes_frame

REPEATS = 30


def main() -> None:
    config = RadarConfig.preset("radareyes-horizontal")
    rng = np.random.default_rng(0)
    shape = (config.chirp_loops, config.n_tx, config.n_rx, config.adc_samples)
    cube = (rng.integers(-2000, 2000, shape) + 1j * rng.integers(-2000, 2000, shape)).astype(
        np.complex64)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_radareyes_frame(root / "re" / "frame_1.bin", cube)
        write_coloradar_frame(root / "co" / "frame_0.bin", cube)
        n_frames = 20
        stream = rng.integers(-2000, 2000, n_frames * cube.size * 2).astype("<i2")
        stream.tofile(root / "adc_data.bin")
        np.save(root / "cube.npy", cube.transpose(3, 0, 2, 1))

        dca = open_capture(root / "adc_data.bin", config, "dca1000")
        dca4 = open_capture(root / "adc_data.bin", config, "dca1000", lanes=4)
        radareyes = open_capture(root / "re", config, "radareyes")
        coloradar = open_capture(root / "co", config, "coloradar")
        npy = open_capture(root / "cube.npy", config, "npy", axes="sample,loop,rx,tx")
        frame_index = iter(range(10**9))

        def plain_int16() -> np.ndarray:
            raw = np.fromfile(root / "co" / "frame_0.bin", dtype="<i2")
            return raw[0::2] + 1j * raw[1::2].astype(np.float32)

        def plain_complex128() -> np.ndarray:
            return np.fromfile(root / "re" / "frame_1.bin", dtype="<c16").astype(np.complex64)

        rows = [
            ("dca1000 2-lane", lambda: dca[next(frame_index) % n_frames], plain_int16),
            ("dca1000 4-lane", lambda: dca4[next(frame_index) % n_frames], plain_int16),
            ("coloradar", lambda: coloradar[0], plain_int16),
            ("radareyes", lambda: radareyes[0], plain_complex128),
            ("npy sample,loop,rx,tx", lambda: npy[0], plain_complex128),
        ]
        print(f"frame: {shape} complex64 ({cube.nbytes / 1e6:.1f} MB in memory), "
              f"median of {REPEATS}")
        print(f"{'format':24s} {'reader ms':>10s} {'plain ms':>10s} {'ratio':>7s}")
        for name, reader, reference in rows:
            t_reader = 1e3 * median_time(reader, REPEATS, warmup=True)[0]
            t_plain = 1e3 * median_time(reference, REPEATS, warmup=True)[0]
            print(f"{name:24s} {t_reader:10.2f} {t_plain:10.2f} {t_reader / t_plain:7.2f}")


if __name__ == "__main__":
    main()
