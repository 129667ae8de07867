//! `PlacingController` and `Command`: the stable-placing controller of `tacflow-control`.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tacflow_control::{
    Base, Ee, FtConfig, FtSensor, FtWrenchSource, PlacingConfig, PlacingController, Rot,
    StepInputs, TactileConfig, TactileSample, TactileWrenchSource, Twist, Wrench, V3,
};

use crate::errors::invalid;
use crate::tracker::PyPairFeatures;

/// The controller with either wrench source.
enum Controller {
    // Boxed: the controllers, with their input checks, are several hundred bytes each.
    Ft(Box<PlacingController<FtWrenchSource>>),
    Tactile(Box<PlacingController<TactileWrenchSource>>),
}

/// The stable-placing controller (paper sections III-B and IV): Hold, Descend, Place, Release,
/// Done (or Fault), turning Curl and Diff (`source="tactile"`) or the wrist F/T wrench alone
/// (`source="ft"`, the baseline) into end-effector velocities. Call `step` once per control
/// period (nominally `nominal_dt_s`, 200 Hz). Keyword settings left None keep the library's
/// defaults (the paper's values where it gives them).
#[pyclass(module = "tacflow", name = "PlacingController", frozen)]
pub struct PyPlacingController {
    inner: std::sync::Mutex<Controller>,
    /// The time of the last step, s on the caller's clock (for `dt`-driven stepping).
    last_time_s: std::sync::Mutex<Option<f64>>,
    source_name: &'static str,
    tactile_config: TactileConfig,
    ft_config: FtConfig,
}

fn set(slot: &mut f64, v: Option<f64>, name: &str, positive: bool) -> PyResult<()> {
    if let Some(v) = v {
        if !v.is_finite() || (positive && v <= 0.0) {
            return Err(invalid(format!(
                "{name} must be a finite{} number, got {v}",
                if positive { " positive" } else { "" }
            )));
        }
        *slot = v;
    }
    Ok(())
}

/// Exactly `N` finite-or-not floats from a sequence (numpy array, tuple, list).
fn floats<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| invalid(format!("{what} must be a sequence or array of {N} numbers")))?;
    v.try_into()
        .map_err(|v: Vec<f64>| invalid(format!("{what} must have {N} numbers, got {}", v.len())))
}

/// The EE orientation from a quaternion (x, y, z, w) or a 3x3 rotation matrix. Non-finite
/// input becomes a non-finite rotation, which the controller answers with a fault (not a
/// guess).
fn orientation(obj: &Bound<'_, PyAny>) -> PyResult<Rot<Base, Ee>> {
    let nan = || {
        Rot::from_quaternion(UnitQuaternion::new_unchecked(Quaternion::new(
            f64::NAN,
            0.0,
            0.0,
            0.0,
        )))
    };
    if let Ok(rows) = obj.extract::<Vec<Vec<f64>>>() {
        if rows.len() != 3 || rows.iter().any(|r| r.len() != 3) {
            return Err(invalid("ee_in_base as a matrix must be 3x3"));
        }
        let m = Matrix3::from_fn(|i, j| rows[i][j]);
        if !m.iter().all(|v| v.is_finite()) {
            return Ok(nan());
        }
        // Orthonormalises a slightly non-orthogonal matrix (forward kinematics rounding).
        let r = Rotation3::from_matrix_eps(&m, 1e-12, 100, Rotation3::identity());
        return Ok(Rot::from_quaternion(UnitQuaternion::from_rotation_matrix(
            &r,
        )));
    }
    let q = floats::<4>(obj, "ee_in_base (a quaternion x, y, z, w or a 3x3 matrix)")?;
    let q = Quaternion::new(q[3], q[0], q[1], q[2]);
    let n = q.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Ok(nan());
    }
    Ok(Rot::from_quaternion(UnitQuaternion::from_quaternion(q)))
}

/// A tactile sample; `now_s` is its capture time when the caller gives none.
fn tactile_sample(obj: &Bound<'_, PyAny>, now_s: f64) -> PyResult<TactileSample> {
    if let Ok(p) = obj.extract::<PyRef<'_, PyPairFeatures>>() {
        return Ok(TactileSample {
            pair: p.inner,
            frames_clear: p.frames_clear,
            captured_s: now_s,
        });
    }
    let v: Vec<f64> = obj.extract().map_err(|_| {
        invalid("tactile must be None, a PairFeatures, or (curl, diff_px[, captured_s])")
    })?;
    match v.as_slice() {
        [c, d] => Ok(TactileSample::from_features(*c as f32, *d as f32, now_s)),
        [c, d, t] => Ok(TactileSample::from_features(*c as f32, *d as f32, *t)),
        _ => Err(invalid(format!(
            "tactile as numbers must be (curl, diff_px) or (curl, diff_px, captured_s), got {} numbers",
            v.len()
        ))),
    }
}

#[pymethods]
impl PyPlacingController {
    #[new]
    #[pyo3(signature = (source = "tactile", *, control_rate_hz = None, hold_duration_s = None,
        descend_speed_m_s = None, contact_force_n = None, target_force_n = None,
        place_timeout_s = None, curl_to_torque_nm = None, diff_to_torque_nm_per_px = None,
        max_tactile_age_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        source: &str,
        control_rate_hz: Option<f64>,
        hold_duration_s: Option<f64>,
        descend_speed_m_s: Option<f64>,
        contact_force_n: Option<f64>,
        target_force_n: Option<f64>,
        place_timeout_s: Option<f64>,
        curl_to_torque_nm: Option<f64>,
        diff_to_torque_nm_per_px: Option<f64>,
        max_tactile_age_s: Option<f64>,
    ) -> PyResult<Self> {
        let mut cfg = PlacingConfig::default();
        set(
            &mut cfg.control_rate_hz,
            control_rate_hz,
            "control_rate_hz",
            true,
        )?;
        set(
            &mut cfg.hold_duration_s,
            hold_duration_s,
            "hold_duration_s",
            true,
        )?;
        set(
            &mut cfg.descend_speed_m_s,
            descend_speed_m_s,
            "descend_speed_m_s",
            true,
        )?;
        set(
            &mut cfg.contact_force_n,
            contact_force_n,
            "contact_force_n",
            true,
        )?;
        set(
            &mut cfg.admittance.target_force_n,
            target_force_n,
            "target_force_n",
            true,
        )?;
        set(
            &mut cfg.place_timeout_s,
            place_timeout_s,
            "place_timeout_s",
            true,
        )?;
        let mut tactile = TactileConfig::default();
        set(
            &mut tactile.gains.curl_to_torque_nm,
            curl_to_torque_nm,
            "curl_to_torque_nm",
            true,
        )?;
        set(
            &mut tactile.gains.diff_to_torque_nm_per_px,
            diff_to_torque_nm_per_px,
            "diff_to_torque_nm_per_px",
            true,
        )?;
        set(
            &mut tactile.max_age_s,
            max_tactile_age_s,
            "max_tactile_age_s",
            true,
        )?;
        let ft = FtConfig::default();
        let (inner, source_name) = match source {
            "tactile" => (
                Controller::Tactile(Box::new(
                    PlacingController::new(cfg, TactileWrenchSource::new(tactile))
                        .map_err(|e| invalid(e.to_string()))?,
                )),
                "tactile",
            ),
            "ft" => (
                Controller::Ft(Box::new(
                    PlacingController::new(cfg, FtWrenchSource::new(ft))
                        .map_err(|e| invalid(e.to_string()))?,
                )),
                "ft",
            ),
            other => {
                return Err(invalid(format!(
                    "source must be \"tactile\" or \"ft\", got {other:?}"
                )))
            }
        };
        Ok(Self {
            inner: std::sync::Mutex::new(inner),
            last_time_s: std::sync::Mutex::new(None),
            source_name,
            tactile_config: tactile,
            ft_config: ft,
        })
    }

    /// One control step. `ee_in_base`: the EE orientation in the robot base frame, a quaternion
    /// (x, y, z, w) or a 3x3 rotation matrix. `ft_raw`: the raw wrist F/T reading in its sensor
    /// frame, (fx, fy, fz, tx, ty, tz) in N and N m (offset not removed). `tactile`: a new
    /// tactile sample since the last step, or None: a PairFeatures (from `pair_features`), or
    /// (curl, diff_px) or (curl, diff_px, captured_s). Times are seconds on one monotonic
    /// clock: `time_s` is the step's time (default: the previous step's plus `dt`, `dt`
    /// defaulting to `nominal_dt_s`; the first step is at 0); `ft_stamp_s` when `ft_raw` was
    /// measured (default `time_s`); a tactile sample without its capture time is taken as
    /// captured at `time_s`. Never raises for non-finite numbers or stale, out-of-order or
    /// frozen data: they stop the controller with a reason, as the Rust controller does.
    #[pyo3(signature = (ee_in_base, ft_raw, tactile = None, dt = None, time_s = None, ft_stamp_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        ee_in_base: &Bound<'_, PyAny>,
        ft_raw: &Bound<'_, PyAny>,
        tactile: Option<&Bound<'_, PyAny>>,
        dt: Option<f64>,
        time_s: Option<f64>,
        ft_stamp_s: Option<f64>,
    ) -> PyResult<PyCommand> {
        let nominal = self.nominal_dt_s();
        let now = {
            let mut last = self.last_time_s.lock().unwrap_or_else(|p| p.into_inner());
            let now = match (time_s, *last) {
                (Some(t), _) => t,
                (None, Some(prev)) => prev + dt.unwrap_or(nominal),
                (None, None) => 0.0,
            };
            *last = Some(now);
            now
        };
        let ee = orientation(ee_in_base)?;
        let w = floats::<6>(ft_raw, "ft_raw (fx, fy, fz, tx, ty, tz)")?;
        let ft_raw: Wrench<FtSensor> =
            Wrench::new(V3::new(w[0], w[1], w[2]), V3::new(w[3], w[4], w[5]));
        let tactile = match tactile.filter(|t| !t.is_none()) {
            Some(t) => Some(tactile_sample(t, now)?),
            None => None,
        };
        let inputs = StepInputs {
            time_s: now,
            ee_in_base: ee,
            ft_raw,
            ft_stamp_s: ft_stamp_s.unwrap_or(now),
            tactile,
        };
        let mut c = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let cmd = match &mut *c {
            Controller::Ft(p) => p.step(&inputs),
            Controller::Tactile(p) => p.step(&inputs),
        };
        Ok(PyCommand { inner: cmd })
    }

    /// Back to Hold at time 0 with a fresh wrench source (references are taken again).
    fn reset(&self) -> PyResult<()> {
        *self.last_time_s.lock().unwrap_or_else(|p| p.into_inner()) = None;
        let mut c = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match &mut *c {
            Controller::Ft(p) => p.reset(FtWrenchSource::new(self.ft_config)),
            Controller::Tactile(p) => p.reset(TactileWrenchSource::new(self.tactile_config)),
        }
        .map_err(|e| invalid(e.to_string()))
    }

    /// The state: "hold", "descend", "place", "release", "done" or "fault".
    #[getter]
    fn state(&self) -> &'static str {
        let c = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match &*c {
            Controller::Ft(p) => p.state().as_str(),
            Controller::Tactile(p) => p.state().as_str(),
        }
    }
    /// Controller time, s since construction or reset.
    #[getter]
    fn time_s(&self) -> f64 {
        let c = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match &*c {
            Controller::Ft(p) => p.time_s(),
            Controller::Tactile(p) => p.time_s(),
        }
    }
    /// The nominal step, s (1 / control_rate_hz).
    #[getter]
    fn nominal_dt_s(&self) -> f64 {
        let c = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match &*c {
            Controller::Ft(p) => p.config().nominal_dt_s(),
            Controller::Tactile(p) => p.config().nominal_dt_s(),
        }
    }
    /// "tactile" or "ft".
    #[getter]
    fn source(&self) -> &'static str {
        self.source_name
    }
}

fn twist6<'py, F: tacflow_control::Frame>(
    py: Python<'py>,
    t: &Twist<F>,
) -> Bound<'py, PyArray1<f64>> {
    let (l, a) = (t.linear.v, t.angular.v);
    Array1::from(vec![l.x, l.y, l.z, a.x, a.y, a.z]).into_pyarray(py)
}

/// What one controller step commands, and why.
#[pyclass(module = "tacflow", name = "Command", frozen)]
pub struct PyCommand {
    inner: tacflow_control::Command,
}

#[pymethods]
impl PyCommand {
    /// EE velocity to command, EE frame, (6,) float64 (vx, vy, vz m/s of the force application
    /// point, wx, wy, wz rad/s).
    #[getter]
    fn twist_ee<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        twist6(py, &self.inner.twist_ee)
    }
    /// The same twist in the robot base frame, (6,) float64.
    #[getter]
    fn twist_base<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        twist6(py, &self.inner.twist_base)
    }
    /// Open the gripper (Release and Done).
    #[getter]
    fn open_gripper(&self) -> bool {
        self.inner.open_gripper
    }
    /// "open" or "closed".
    #[getter]
    fn gripper(&self) -> &'static str {
        if self.inner.open_gripper {
            "open"
        } else {
            "closed"
        }
    }
    /// The state after this step.
    #[getter]
    fn state(&self) -> &'static str {
        self.inner.state.as_str()
    }
    /// Why motion is stopped (a fault, or the tactile watchdog), in words, or None.
    #[getter]
    fn stop_reason(&self) -> Option<String> {
        self.inner.stop.map(|s| s.to_string())
    }
    /// The stop latches the Fault state (False for the tactile watchdog, or no stop).
    #[getter]
    fn is_fault(&self) -> bool {
        self.inner.stop.is_some_and(|s| s.is_fault())
    }
    /// Transitions made in this step: (from, to, time_s, cause) tuples.
    #[getter]
    fn transitions(&self) -> Vec<(&'static str, &'static str, f64, String)> {
        self.inner
            .transitions
            .iter()
            .map(|t| {
                let cause = match t.cause {
                    tacflow_control::TransitionCause::Fault(r) => format!("fault: {r}"),
                    c => format!("{c:?}"),
                };
                (t.from.as_str(), t.to.as_str(), t.time_s, cause)
            })
            .collect()
    }
    /// Controller time after this step, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.inner.time_s
    }
    /// The source's residuals this step: [Diff px, Curl] (tactile, reference-subtracted) or
    /// [tau_x, tau_y] N m (F/T), or None when no estimate was made.
    #[getter]
    fn residual(&self) -> Option<[f64; 2]> {
        self.inner.estimate.map(|e| e.residual)
    }
    /// The command as a dict of plain Python values.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("twist_ee", self.twist_ee(py))?;
        d.set_item("twist_base", self.twist_base(py))?;
        d.set_item("gripper", self.gripper())?;
        d.set_item("state", self.state())?;
        d.set_item("stop_reason", self.stop_reason())?;
        d.set_item("is_fault", self.is_fault())?;
        d.set_item("transitions", self.transitions())?;
        d.set_item("time_s", self.time_s())?;
        d.set_item("residual", self.residual())?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Command(state={:?}, gripper={:?}, stop_reason={:?}, time_s={:.3})",
            self.state(),
            self.gripper(),
            self.stop_reason(),
            self.inner.time_s
        )
    }
}
