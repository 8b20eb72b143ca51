"""ISO 2631-1 in words: which evaluation method applies to a run, with its figures."""

from __future__ import annotations

from halftruck_phys.comfort import evaluation_method


def comfort_sentence(indices: dict, duration: float) -> str:
    """Which ISO 2631-1 evaluation method applies to a run, in one sentence with its figures."""
    e = evaluation_method(indices["crest_factor_w"], indices["ride_rms_w"], indices["mtvv"],
                          indices["vdv_w"], duration)
    figures = (f"weighted r.m.s. {indices['ride_rms_w']:.4g} m/s^2, crest factor "
               f"{e['crest_factor']:.3g}, MTVV/a_w {e['mtvv_ratio']:.3g}, "
               f"VDV/(a_w T^1/4) {e['vdv_ratio']:.3g}")
    if e["method"] == "basic":
        return (f"ISO 2631-1: the basic method (weighted r.m.s.) applies ({figures}; limits 9, "
                f"1.5, 1.75).")
    return (f"ISO 2631-1: the basic method underestimates this run ({'; '.join(e['reasons'])}); "
            f"use the running r.m.s. (MTVV {indices['mtvv']:.4g} m/s^2) and VDV "
            f"({indices['vdv_w']:.4g} m/s^1.75) ({figures}).")
