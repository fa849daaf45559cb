//! Numbers and frames as the description files write them.

use crate::SceneError;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// The reader of one file: what its errors name.
#[derive(Clone, Copy, Debug)]
pub(crate) struct File<'a>(pub(crate) &'a str);

impl File<'_> {
    pub(crate) fn malformed(&self, what: impl Into<String>) -> SceneError {
        SceneError::Malformed {
            file: self.0.to_string(),
            what: what.into(),
        }
    }

    pub(crate) fn unsupported(&self, what: impl Into<String>) -> SceneError {
        SceneError::Unsupported {
            file: self.0.to_string(),
            what: what.into(),
        }
    }

    /// `text` as finite numbers, `n` of them where `n` is given.
    pub(crate) fn numbers(
        &self,
        text: &str,
        n: Option<usize>,
        what: &str,
    ) -> Result<Vec<f64>, SceneError> {
        let v: Vec<f64> = text
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| self.malformed(format!("{what} {text:?} is not a list of numbers")))?;
        if v.iter().any(|x: &f64| !x.is_finite()) {
            return Err(self.malformed(format!("{what} {text:?} is not finite")));
        }
        match n {
            Some(n) if v.len() != n => {
                Err(self.malformed(format!("{what} {text:?} has {} numbers, not {n}", v.len())))
            }
            _ => Ok(v),
        }
    }

    pub(crate) fn vector(&self, text: &str, what: &str) -> Result<Vector3<f64>, SceneError> {
        let v = self.numbers(text, Some(3), what)?;
        Ok(Vector3::new(v[0], v[1], v[2]))
    }

    /// A `w x y z` quaternion, normalised as MuJoCo does.
    pub(crate) fn quaternion(
        &self,
        text: &str,
        what: &str,
    ) -> Result<UnitQuaternion<f64>, SceneError> {
        let q = self.numbers(text, Some(4), what)?;
        let q = Quaternion::new(q[0], q[1], q[2], q[3]);
        if q.norm() < 1e-9 {
            return Err(self.malformed(format!("{what} is zero")));
        }
        Ok(UnitQuaternion::from_quaternion(q))
    }
}

/// A pose from a translation and a rotation.
pub(crate) fn pose(position: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(position), rotation)
}

/// The rotation that turns z onto `axis` (a half turn about x for -z), as MuJoCo orients a
/// `fromto` geom.
pub(crate) fn z_onto(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    })
}

/// `text` without its `<!-- -->` comments. MuJoCo reads comments that hold `--` (the
/// descriptions' notes quote command lines), which XML forbids and strict readers refuse.
pub fn without_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        match rest[start + 4..].find("-->") {
            Some(end) => rest = &rest[start + 4 + end + 3..],
            None => rest = "",
        }
    }
    out.push_str(rest);
    out
}
