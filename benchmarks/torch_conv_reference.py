#!/usr/bin/env python3
"""PyTorch reference for benchmarks/bench_conv.cpp and bench_backbone.cpp: the same networks on one thread.

--net conv (bench_conv): 4 stages, 3 -> 16 -> 32 -> 64 -> 128 channels on 64x64 RGB, each
[stride-2 3x3 conv (no bias) -> GroupNorm(8) -> ReLU = h; 3x3 conv -> GroupNorm(8) = r; relu(h + r)].
--net backbone (bench_backbone, nn/backbone.hpp's default): a 3x3 stem of 16 -> GroupNorm(8) -> ReLU,
then 4 basic blocks of 16, 32, 64, 128 channels, each relu(GN(conv3x3(relu(GN(conv3x3 s2(x))))) +
GN(conv1x1 s2(x))), convolutions without bias, on 64x64 RGB: output 128 x 4 x 4.
--net adapter (bench_backbone, SpatialAdapter): over that 128 x 4 x 4 feature map, a spatial learned
embedding of 8 masks, Linear(1024 -> 256), LayerNorm, tanh (--net adapter_conv1x1: the same with the
Linear as a 1x1 convolution, on oneDNN instead of Debian's netlib BLAS).
Forward under torch.no_grad() (a frozen backbone, act()), and forward + backward of mean(output)
into every parameter (the input takes no gradient), at batch 256 and batch 1.

Run pinned to one core, as the C++ benchmarks: taskset -c 1 /usr/bin/python3 benchmarks/torch_conv_reference.py
--net backbone --keep-memory (Debian's python3-torch lives in /usr/lib/python3/dist-packages: use
/usr/bin/python3 if another python3 comes first in PATH.)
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


def conv_backbone():
    return nn.Sequential(Stage(3, 16), Stage(16, 32), Stage(32, 64), Stage(64, 128))


def conv_norm(c_in, c, kernel, stride):
    return nn.Sequential(nn.Conv2d(c_in, c, kernel, stride=stride, padding=kernel // 2, bias=False), nn.GroupNorm(8, c))


class BasicBlock(nn.Module):
    """nn/backbone.hpp's stage: a ResNet basic block that halves the size, with a 1x1 shortcut."""

    def __init__(self, c_in, c):
        super().__init__()
        self.conv1 = conv_norm(c_in, c, 3, 2)
        self.conv2 = conv_norm(c, c, 3, 1)
        self.shortcut = conv_norm(c_in, c, 1, 2)

    def forward(self, x):
        return torch.relu(self.conv2(torch.relu(self.conv1(x))) + self.shortcut(x))


def module_backbone():
    return nn.Sequential(conv_norm(3, 16, 3, 1), nn.ReLU(), BasicBlock(16, 16), BasicBlock(16, 32), BasicBlock(32, 64),
                         BasicBlock(64, 128))


class Adapter(nn.Module):
    """SpatialAdapter: masks (F x H x W) over each channel, Linear(C F -> features), LayerNorm, tanh.
    as_conv: the Linear as a 1x1 convolution, which runs on oneDNN (Debian's torch runs nn.Linear on
    the netlib reference BLAS, several times slower)."""

    def __init__(self, channels=128, size=4, masks=8, features=256, as_conv=False):
        super().__init__()
        self.masks = nn.Parameter(torch.rand(masks, size, size) * 0.5 - 0.25)
        self.as_conv = as_conv
        self.linear = nn.Conv2d(channels * masks, features, 1) if as_conv else nn.Linear(channels * masks, features)
        self.norm = nn.LayerNorm(features)

    def forward(self, x):
        e = torch.einsum("bchw,fhw->bcf", x, self.masks).reshape(x.shape[0], -1)
        y = self.linear(e[:, :, None, None])[:, :, 0, 0] if self.as_conv else self.linear(e)
        return torch.tanh(self.norm(y))


NETS = {"conv": (conv_backbone, (3, 64, 64)), "backbone": (module_backbone, (3, 64, 64)), "adapter": (Adapter, (128, 4, 4)),
        "adapter_conv1x1": (lambda: Adapter(as_conv=True), (128, 4, 4))}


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
    """Tells glibc's malloc to keep freed memory (no mmap at all, no trimming), so that tensors freed
    and allocated again every iteration do not fault their pages in again. (An mmap threshold alone
    stops at 32 MiB, below the module backbone's 67 MB stem activations at batch 256.)"""
    libc = ctypes.CDLL("libc.so.6")
    M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD, M_MMAP_MAX = -1, -2, -3, -4
    ok = (libc.mallopt(M_MMAP_THRESHOLD, 32 << 20) and libc.mallopt(M_MMAP_MAX, 0) and libc.mallopt(M_TRIM_THRESHOLD, 1 << 30)
          and libc.mallopt(M_TOP_PAD, 64 << 20))
    if not ok:
        raise RuntimeError("mallopt failed")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--min-time", type=float, default=1.0, help="seconds of CPU time per measurement")
    parser.add_argument("--net", choices=[*NETS, "all"], default="conv", help="which network (see the top)")
    parser.add_argument("--channels-last", action="store_true", help="NHWC tensors and weights (torch.channels_last)")
    parser.add_argument("--keep-memory", action="store_true",
                        help="glibc keeps freed memory: without it, every iteration at batch 256 faults its activations' "
                             "pages in again (about half of the CPU time on this machine)")
    args = parser.parse_args()
    if args.keep_memory:
        keep_memory()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    fmt = torch.channels_last if args.channels_last else torch.contiguous_format
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, mkldnn {torch.backends.mkldnn.is_available()}, "
          f"{'channels_last' if args.channels_last else 'NCHW'}, {'keep-memory' if args.keep_memory else 'default malloc'}")
    print(f"{'case':<36}{'CPU ms':>10}{'images/s':>12}")
    for name in NETS if args.net == "all" else [args.net]:
        make, shape = NETS[name]
        net = make().to(memory_format=fmt)
        for batch in (256, 1):
            x = torch.rand(batch, *shape).contiguous(memory_format=fmt)

            def forward():
                with torch.no_grad():
                    net(x)

            def forward_backward():
                net.zero_grad(set_to_none=False)
                net(x).mean().backward()

            for case, fn in (("forward", forward), ("forward+backward", forward_backward)):
                t = time_it(fn, args.min_time)
                print(f"{name + ' ' + case + '/' + str(batch):<36}{t * 1e3:>10.3f}{batch / t:>12.1f}")


if __name__ == "__main__":
    main()
