//! numpy arrays in and out, without per-element Python calls. Inputs of any float (or, for
//! indices, integer) dtype are accepted; wrong shapes, dtypes and non-finite values are
//! `ValueError`s naming the object and the argument.

use glam::{Vec2, Vec3};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn describe(obj: &Bound<'_, PyAny>) -> String {
    if let Ok(a) = obj.cast::<numpy::PyUntypedArray>() {
        format!("dtype {} and shape {:?}", a.dtype(), a.shape())
    } else {
        format!("a {}", obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "value".into()))
    }
}

/// An `(N, cols)` float array as rows of f32 (through float64 when needed).
pub fn float_rows(owner: &str, what: &str, obj: &Bound<'_, PyAny>, cols: usize) -> PyResult<Vec<f32>> {
    let np = obj.py().import("numpy")?;
    // numpy.asarray accepts lists and arrays of any numeric dtype; bool/object/str are rejected.
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyValueError::new_err(format!("{owner}: {what} must be a numeric array of shape (N, {cols}), got {}", describe(&arr))));
    }
    let arr = arr.call_method1("astype", ("float32",))?;
    let a = arr.cast::<PyArrayDyn<f32>>().map_err(|_| PyValueError::new_err(format!("{owner}: {what} is not an array")))?;
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[1] != cols {
        return Err(PyValueError::new_err(format!("{owner}: {what} must have shape (N, {cols}), got shape {shape:?}")));
    }
    let ro = a.readonly();
    let data: Vec<f32> = match ro.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => ro.as_array().iter().copied().collect(),
    };
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{owner}: {what} row {} has a non-finite value ({})", i / cols, data[i])));
    }
    Ok(data)
}

pub fn vec3s(owner: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec3>> {
    Ok(float_rows(owner, what, obj, 3)?.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
}

/// UVs in Blender's convention (v up) to the engine's image convention (v down).
pub fn uvs(owner: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec2>> {
    Ok(float_rows(owner, what, obj, 2)?.chunks_exact(2).map(|c| Vec2::new(c[0], 1.0 - c[1])).collect())
}

/// An integer array of shape `(M, cols)` (or `(M,)` when `cols` is 1), values ≥ 0.
pub fn index_rows(owner: &str, what: &str, obj: &Bound<'_, PyAny>, cols: usize) -> PyResult<Vec<u32>> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let shape_ok = if cols == 1 { shape.len() == 1 } else { shape.len() == 2 && shape[1] == cols };
    if !matches!(kind.as_str(), "i" | "u") || !shape_ok {
        let want = if cols == 1 { "(M,)".to_string() } else { format!("(M, {cols})") };
        return Err(PyValueError::new_err(format!("{owner}: {what} must be an integer array of shape {want}, got {}", describe(&arr))));
    }
    let arr64 = arr.call_method1("astype", ("int64",))?;
    let a = arr64.cast::<PyArrayDyn<i64>>().map_err(|_| PyValueError::new_err(format!("{owner}: {what} is not an array")))?;
    let ro = a.readonly();
    let data: Vec<i64> = ro.as_array().iter().copied().collect();
    if let Some(i) = data.iter().position(|&v| v < 0 || v > u32::MAX as i64) {
        return Err(PyValueError::new_err(format!("{owner}: {what} entry {} is {} (out of range)", i, data[i])));
    }
    Ok(data.into_iter().map(|v| v as u32).collect())
}

/// A colour or vector argument of `n` finite floats.
pub fn floats<const N: usize>(owner: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f32; N]> {
    let v: Vec<f64> = obj.extract().map_err(|_| PyValueError::new_err(format!("{owner}: {what} must be a sequence of {N} numbers")))?;
    if v.len() < N || v.len() > N + 1 {
        return Err(PyValueError::new_err(format!("{owner}: {what} must have {N} components, got {}", v.len())));
    }
    let mut out = [0f32; N];
    for i in 0..N {
        if !v[i].is_finite() {
            return Err(PyValueError::new_err(format!("{owner}: {what} component {i} is not finite ({})", v[i])));
        }
        out[i] = v[i] as f32;
    }
    Ok(out)
}

pub fn finite(owner: &str, what: &str, v: f64) -> PyResult<f32> {
    if !v.is_finite() {
        return Err(PyValueError::new_err(format!("{owner}: {what} must be finite, got {v}")));
    }
    Ok(v as f32)
}

/// [`floats`] with a default for a missing (or `None`) argument.
pub fn floats_or<const N: usize>(owner: &str, what: &str, obj: Option<&Bound<'_, PyAny>>, default: [f32; N]) -> PyResult<[f32; N]> {
    match obj {
        Some(o) if !o.is_none() => floats::<N>(owner, what, o),
        _ => Ok(default),
    }
}

/// An image array of shape (H, W, C) with C one of `channels`: `(width, height, C, pixels)`,
/// rows top to bottom, values finite.
pub fn image_rows(owner: &str, what: &str, obj: &Bound<'_, PyAny>, channels: &[usize]) -> PyResult<(u32, u32, usize, Vec<f32>)> {
    let shape: Vec<usize> = obj.getattr("shape").and_then(|s| s.extract()).map_err(|_| PyValueError::new_err(format!("{owner}: {what} must be an (H, W, C) array")))?;
    if shape.len() != 3 || !channels.contains(&shape[2]) || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("{owner}: {what} must have shape (H, W, {}), got {shape:?}", channels.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("|"))));
    }
    let flat = obj.call_method1("reshape", ((shape[0] * shape[1], shape[2]),))?;
    let px = float_rows(owner, what, &flat, shape[2])?;
    Ok((shape[1] as u32, shape[0] as u32, shape[2], px))
}

/// A single-channel image of shape (H, W): `(width, height, values)`.
pub fn scalar_image(owner: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyResult<(u32, u32, Vec<f32>)> {
    let shape: Vec<usize> = obj.getattr("shape").and_then(|s| s.extract()).map_err(|_| PyValueError::new_err(format!("{owner}: {what} must be an (H, W) array")))?;
    if shape.len() != 2 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("{owner}: {what} must have shape (H, W), got {shape:?}")));
    }
    let flat = obj.call_method1("reshape", ((shape[0] * shape[1], 1),))?;
    let px = float_rows(owner, what, &flat, 1)?;
    Ok((shape[1] as u32, shape[0] as u32, px))
}
