"""Dump FrogSlider()'s model (paper scene) for fs_host.c; run the linux .so on it for reference."""
import sys
sys.path.insert(0, "/work/wt_cstep")
sys.path.insert(0, "/work/wt_cstep/tools_tmp")
import numpy as np
from frogslider_core import FrogSlider
from cdriver import model_of

s = FrogSlider()
mo = model_of(s)
c = mo.c
hdr = [c.eps1, c.gamma, c.Bi, c.m0, c.F_static, c.ltol, c.h_max, c.p_max, c.max_steps,
       c.max_events, c.want_z, c.want_theta, c.want_center, c.tail_p, c.tail_face,
       c.tail_center, c.K, c.M, c.S, c.law.f_c, c.law.f_s, c.law.v_s, c.law.f_v]
with open(sys.argv[1], "wb") as f:
    f.write(np.array(hdr, dtype=float).tobytes())
    for k in mo.ARRAYS:
        f.write(np.ascontiguousarray(mo.arrays[k], dtype=float).tobytes())
