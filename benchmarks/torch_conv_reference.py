#!/usr/bin/env python3
"""PyTorch reference for benchmarks/bench_conv.cpp: the same backbone on one thread.

4 stages, 3 -> 16 -> 32 -> 64 -> 128 channels on 64x64 RGB, each
[stride-2 3x3 conv (no bias) -> GroupNorm(8) -> ReLU = h; 3x3 conv -> GroupNorm(8) = r; relu(h + r)].
Forward under torch.no_grad() (a frozen backbone, act()), and forward + backward of mean(output)
into every parameter (the images take no gradient), at batch 256 and batch 1.

Run pinned to one core, as bench_conv: taskset -c 0 python3 benchmarks/torch_conv_reference.py
(Debian's python3-torch lives in /usr/lib/python3/dist-packages: use /usr/bin/python3 if another
python3 comes first in PATH.)
"""
import argparse
import ctypes
import time

import torch
from torch import nn


class Stage(nn.Module):
    def __init__(self, c_in, c):
        super().__init__()
        self.down = nn.Conv2d(c_in, c, 3, stride=2, padding=1, bias=False)
        self.gn1 = nn.GroupNorm(8, c)
        self.conv = nn.Conv2d(c, c, 3, stride=1, padding=1, bias=False)
        self.gn2 = nn.GroupNorm(8, c)

    def forward(self, x):
        h = torch.relu(self.gn1(self.down(x)))
        r = self.gn2(self.conv(h))
        return torch.relu(h + r)


def backbone():
    return nn.Sequential(Stage(3, 16), Stage(16, 32), Stage(32, 64), Stage(64, 128))


def time_it(fn, min_time):
    fn()  # warm-up
    fn()
    runs, start = 0, time.process_time()
    while True:
        fn()
        runs += 1
        elapsed = time.process_time() - start
        if elapsed >= min_time and runs >= 3:
            return elapsed / runs


def keep_memory():
    """Tells glibc's malloc to keep freed memory (no mmap for blocks under 32 MiB, no trimming), so
    that tensors freed and allocated again every iteration do not fault their pages in again."""
    libc = ctypes.CDLL("libc.so.6")
    M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
    ok = libc.mallopt(M_MMAP_THRESHOLD, 32 << 20) and libc.mallopt(M_TRIM_THRESHOLD, 1 << 30) and libc.mallopt(M_TOP_PAD, 64 << 20)
    if not ok:
        raise RuntimeError("mallopt failed")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--min-time", type=float, default=1.0, help="seconds of CPU time per measurement")
    parser.add_argument("--channels-last", action="store_true", help="NHWC tensors and weights (torch.channels_last)")
    parser.add_argument("--keep-memory", action="store_true",
                        help="glibc keeps freed memory: without it, every iteration at batch 256 faults its activations' "
                             "pages in again (about half of the CPU time on this machine)")
    args = parser.parse_args()
    if args.keep_memory:
        keep_memory()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = backbone()
    fmt = torch.channels_last if args.channels_last else torch.contiguous_format
    net = net.to(memory_format=fmt)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, mkldnn {torch.backends.mkldnn.is_available()}, "
          f"{'channels_last' if args.channels_last else 'NCHW'}, {'keep-memory' if args.keep_memory else 'default malloc'}")
    print(f"{'case':<28}{'CPU ms':>10}{'images/s':>12}")
    for batch in (256, 1):
        x = torch.rand(batch, 3, 64, 64).contiguous(memory_format=fmt)

        def forward():
            with torch.no_grad():
                net(x)

        def forward_backward():
            net.zero_grad(set_to_none=False)
            net(x).mean().backward()

        for name, fn in (("forward", forward), ("forward+backward", forward_backward)):
            t = time_it(fn, args.min_time)
            print(f"{name + '/' + str(batch):<28}{t * 1e3:>10.3f}{batch / t:>12.1f}")


if __name__ == "__main__":
    main()
