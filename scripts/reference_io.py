"""Shared by the scripts that make Mitsuba reference images (make_*references.py):
turn K independent chunk renders into the stored mean and standard error."""
import json
import os

import numpy as np


def save_reference(path, chunks: np.ndarray, meta: dict) -> dict:
    """chunks: (K, H, W, 3) independent renders. Stores mean and stderr of the mean.

    stderr is only used as a tolerance, so float16's ~3 significant digits
    suffice. The mean is stored as float16 only if its rounding error (up to
    2^-11 relative) is below 0.1 standard errors for 99% of the noisy pixels;
    otherwise float32 (about 2x the file size). Returns a summary for printing."""
    k = chunks.shape[0]
    mean = chunks.mean(0)
    stderr = chunks.std(0, ddof=1) / np.sqrt(k)
    s16 = stderr.astype(np.float16)
    m16 = mean.astype(np.float16)
    assert np.isfinite(m16).all() and np.isfinite(s16).all()
    noisy = stderr > 1e-3 * np.abs(mean)  # skip pixels that are (nearly) constant, e.g. the light
    ratio = float(np.percentile(np.abs(m16 - mean)[noisy] / stderr[noisy], 99))
    # The noiseless pixels (an environment seen directly) are compared to a relative floor of 1e-4
    # (tests/test_render.py, compare_to_reference), which float16's 2^-11 rounding can exceed.
    exact_err = np.abs(m16 - mean)[~noisy] / np.maximum(np.abs(mean[~noisy]), 1e-30)
    if ratio > 0.1 or (exact_err.size and float(exact_err.max()) > 1e-5):
        m16 = mean.astype(np.float32)
    np.savez_compressed(path, mean=m16, stderr=s16, spp_total=np.int64(meta["spp_total"]),
                        chunks=np.int64(k), metadata=np.array(json.dumps(meta)))
    return {"dtype": str(m16.dtype), "mb": os.path.getsize(path) / 1e6, "ratio": ratio,
            "median_rel_stderr": float(np.median(stderr[noisy] / np.maximum(mean[noisy], 1e-6))),
            "channel_means": mean.mean(axis=(0, 1))}


def summary(path, chunks: int, spp: int, seconds: float, info: dict) -> str:
    """One line saying what save_reference stored, for the scripts' logs."""
    return (f"{path.name}: {chunks} x {spp} = {chunks * spp} spp in {seconds:.1f}s, dtype {info['dtype']}, "
            f"{info['mb']:.2f} MB, p99 f16-quant/stderr {info['ratio']:.3f}, "
            f"median rel. stderr {info['median_rel_stderr']:.4f}, "
            f"channel means {np.round(info['channel_means'], 5).tolist()}")
