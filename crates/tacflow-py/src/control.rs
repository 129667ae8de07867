//! `PlacingController` and `Command`: the stable-placing controller of `tacflow-control`.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyDict, PyString, PyType};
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
/// defaults (the paper's values where it gives them). `stop_on_gross_slip=True` stops Descend
/// or Place (a latched fault, kind "GrossSlip") on a `PairFeatures` sample whose frames report
/// gross slip; off by default.
///
/// Inputs reach the Rust controller as given, never repaired: a quaternion is passed on
/// unnormalised, a matrix is judged by the same unit-norm tolerance
/// (`UNIT_QUATERNION_TOLERANCE`), and the controller refuses what it would refuse from Rust,
/// with the same fault.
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

/// `numbers.Real`, looked up once.
static REAL: PyOnceLock<Py<PyType>> = PyOnceLock::new();

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// One real number, as given: a Python int or float, a numpy integer or floating scalar (a
/// `numbers.Real` that is not a bool). A bool, a complex number (numpy's would drop its
/// imaginary part), a string or an array (numpy's size-1 arrays convert to a float) is refused,
/// not converted. NaN and infinities pass: the controller answers them with a fault.
fn real(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let py = obj.py();
    let is_real = obj.is_instance(REAL.import(py, "numbers", "Real")?)?;
    if !is_real || obj.is_instance_of::<PyBool>() {
        return Err(invalid(format!(
            "{what} must be a real number, got {}",
            type_name(obj)
        )));
    }
    obj.extract::<f64>()
        .map_err(|e| invalid(format!("{what} must be a real number: {e}")))
}

/// `real` for an optional keyword argument.
fn real_opt(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<f64>> {
    obj.filter(|o| !o.is_none())
        .map(|o| real(o, what))
        .transpose()
}

/// The items of a one-dimensional sequence: a list, a tuple or a 1-D numpy array of a real
/// dtype. A 2-D array (e.g. a (6, 1) column), a bool/complex/object array, a str or bytes is
/// refused.
fn items<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    items_nd(obj, what, 1)
}

/// `items` of a sequence whose numpy form has `ndim` dimensions (2 for a matrix's rows).
fn items_nd<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    ndim: usize,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() != ndim {
            return Err(invalid(format!(
                "{what} must have {ndim} dimension(s), got an array of shape {:?}",
                arr.shape()
            )));
        }
        let kind = arr.dtype().kind();
        if !matches!(kind, b'f' | b'i' | b'u') {
            return Err(invalid(format!(
                "{what} must hold real numbers, got an array of dtype kind {:?}",
                kind as char
            )));
        }
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Err(invalid(format!(
            "{what} must be a sequence of numbers, got {}",
            type_name(obj)
        )));
    }
    obj.extract::<Vec<Bound<'py, PyAny>>>().map_err(|_| {
        invalid(format!(
            "{what} must be a sequence or array of numbers, got {}",
            type_name(obj)
        ))
    })
}

/// Exactly `N` real numbers (each as `real` takes it) from a sequence or 1-D array.
fn floats<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let v = items(obj, what)?;
    if v.len() != N {
        return Err(invalid(format!(
            "{what} must have {N} numbers, got {}",
            v.len()
        )));
    }
    let mut out = [0.0; N];
    for (o, item) in out.iter_mut().zip(&v) {
        *o = real(item, what)?;
    }
    Ok(out)
}

/// A row of a matrix: a list, tuple or array, not a number.
fn is_row(obj: &Bound<'_, PyAny>) -> bool {
    obj.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() > 0)
        || (!obj.is_instance_of::<PyString>() && obj.extract::<Vec<Bound<'_, PyAny>>>().is_ok())
}

/// The EE orientation from a quaternion (x, y, z, w) or a 3x3 rotation matrix, as given: the
/// quaternion is not normalised, the matrix not orthonormalised. `Rot::from_matrix` carries a
/// matrix's distance from a rotation into its quaternion's norm, so the controller's own
/// unit-norm check judges both forms alike and refuses a non-rotation with the same fault
/// (`NonUnitRotation`); non-finite numbers become a non-finite rotation (`InvalidInput`).
fn orientation(obj: &Bound<'_, PyAny>) -> PyResult<Rot<Base, Ee>> {
    const WHAT: &str = "ee_in_base (a quaternion x, y, z, w or a 3x3 matrix)";
    let matrix = match obj.cast::<PyUntypedArray>() {
        Ok(a) => match a.ndim() {
            1 => false,
            2 => true,
            _ => {
                return Err(invalid(format!(
                    "{WHAT} must be a (4,) or (3, 3) array, got shape {:?}",
                    a.shape()
                )))
            }
        },
        Err(_) => items(obj, WHAT)?.first().is_some_and(is_row),
    };
    if matrix {
        let rows = items_nd(obj, WHAT, 2)?;
        let shape_err =
            |got: String| invalid(format!("ee_in_base as a matrix must be 3x3, got {got}"));
        if rows.len() != 3 {
            return Err(shape_err(format!("{} rows", rows.len())));
        }
        let mut m = Matrix3::zeros();
        for (i, row) in rows.iter().enumerate() {
            let r = items(row, "a row of ee_in_base")?;
            if r.len() != 3 {
                return Err(shape_err(format!("a row of {}", r.len())));
            }
            for (j, v) in r.iter().enumerate() {
                m[(i, j)] = real(v, "ee_in_base")?;
            }
        }
        return Ok(Rot::from_matrix(&m));
    }
    let q = floats::<4>(obj, WHAT)?;
    Ok(Rot::from_quaternion(UnitQuaternion::new_unchecked(
        Quaternion::new(q[3], q[0], q[1], q[2]),
    )))
}

/// A tactile sample; `now_s` is its capture time when the caller gives none. Curl and Diff
/// are float32 in the controller (as the trackers give them): a number is rounded to the
/// nearest float32, and one beyond float32's range becomes infinite, which the controller
/// refuses as non-finite.
fn tactile_sample(obj: &Bound<'_, PyAny>, now_s: f64) -> PyResult<TactileSample> {
    let pair = |p: &PyPairFeatures, captured_s: f64| TactileSample {
        pair: p.inner,
        frames_clear: p.frames_clear,
        captured_s,
        gross_slip: p.gross_slip,
    };
    if let Ok(p) = obj.extract::<PyRef<'_, PyPairFeatures>>() {
        return Ok(pair(&p, now_s));
    }
    const FORMS: &str =
        "tactile must be None, a PairFeatures, (PairFeatures, captured_s), or (curl, diff_px[, captured_s])";
    let v = items(obj, "tactile").map_err(|_| invalid(FORMS))?;
    if let [p, t] = v.as_slice() {
        if let Ok(p) = p.extract::<PyRef<'_, PyPairFeatures>>() {
            return Ok(pair(&p, real(t, "tactile captured_s")?));
        }
    }
    let num = |i: usize, what: &str| real(&v[i], what);
    match v.len() {
        2 => Ok(TactileSample::from_features(
            num(0, "tactile curl")? as f32,
            num(1, "tactile diff_px")? as f32,
            now_s,
        )),
        3 => Ok(TactileSample::from_features(
            num(0, "tactile curl")? as f32,
            num(1, "tactile diff_px")? as f32,
            num(2, "tactile captured_s")?,
        )),
        n => Err(invalid(format!(
            "{FORMS}; tactile as numbers must be (curl, diff_px) or (curl, diff_px, captured_s), got {n} numbers"
        ))),
    }
}

#[pymethods]
impl PyPlacingController {
    #[new]
    #[pyo3(signature = (source = "tactile", *, control_rate_hz = None, hold_duration_s = None,
        descend_speed_m_s = None, contact_force_n = None, target_force_n = None,
        place_timeout_s = None, curl_to_torque_nm = None, diff_to_torque_nm_per_px = None,
        max_tactile_age_s = None, stop_on_gross_slip = false))]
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
        stop_on_gross_slip: bool,
    ) -> PyResult<Self> {
        let mut cfg = PlacingConfig {
            stop_on_gross_slip,
            ..PlacingConfig::default()
        };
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
    /// (x, y, z, w) or a 3x3 rotation matrix (columns the EE axes in the base frame), taken as
    /// given: the quaternion is not normalised and the matrix not orthonormalised, so the
    /// controller refuses either when it is not a rotation within `UNIT_QUATERNION_TOLERANCE`
    /// (1e-6 on the quaternion's norm; for a matrix, on the square root of each singular value:
    /// all within about 1 +- 2e-6 and det > 0, which forward kinematics' rounding, 1e-15 in
    /// float64 and 1e-7 in float32, is well inside), with the fault "ee_in_base is not a unit
    /// quaternion (norm N)". A matrix reports the norm of the quaternion that scales alike:
    /// sqrt(k) for a rotation scaled by k, 0 for a zero, singular or reflected (det < 0)
    /// matrix, that of its worst axis for a shear. `ft_raw`: the raw wrist F/T reading in its
    /// sensor frame, (fx, fy, fz, tx, ty, tz) in N and N m (offset not removed). `tactile`: a
    /// new tactile sample since the last step, or None: a PairFeatures (from
    /// `pair_features`) or (PairFeatures, captured_s), or (curl, diff_px) or (curl, diff_px,
    /// captured_s); Curl and Diff are float32 in the controller. Times are seconds on one
    /// monotonic clock: `time_s` is the step's time (default: the previous step's plus `dt`,
    /// `dt` defaulting to `nominal_dt_s`; the first step is at 0; giving both `time_s` and
    /// `dt` is an error, as one would be ignored); `ft_stamp_s` when `ft_raw` was measured
    /// (default `time_s`); a tactile sample without its capture time is taken as captured at
    /// `time_s`. Every number must be a real number (int, float, numpy integer or float):
    /// a bool, complex, string or wrongly shaped array raises InvalidInputError. Never raises
    /// for non-finite numbers or a non-rotation, stale, out-of-order or frozen data: they stop
    /// the controller with a reason, as the Rust controller does.
    #[pyo3(signature = (ee_in_base, ft_raw, tactile = None, dt = None, time_s = None, ft_stamp_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        ee_in_base: &Bound<'_, PyAny>,
        ft_raw: &Bound<'_, PyAny>,
        tactile: Option<&Bound<'_, PyAny>>,
        dt: Option<&Bound<'_, PyAny>>,
        time_s: Option<&Bound<'_, PyAny>>,
        ft_stamp_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyCommand> {
        let dt = real_opt(dt, "dt")?;
        let time_s = real_opt(time_s, "time_s")?;
        let ft_stamp_s = real_opt(ft_stamp_s, "ft_stamp_s")?;
        if time_s.is_some() && dt.is_some() {
            return Err(invalid(
                "give time_s or dt, not both (dt only sets the time when time_s is not given)",
            ));
        }
        // Everything is converted before the clock moves: a refused argument leaves the
        // controller as it was.
        let ee = orientation(ee_in_base)?;
        let w = floats::<6>(ft_raw, "ft_raw (fx, fy, fz, tx, ty, tz)")?;
        let ft_raw: Wrench<FtSensor> =
            Wrench::new(V3::new(w[0], w[1], w[2]), V3::new(w[3], w[4], w[5]));
        let nominal = self.nominal_dt_s();
        let mut last = self.last_time_s.lock().unwrap_or_else(|p| p.into_inner());
        let now = match (time_s, *last) {
            (Some(t), _) => t,
            (None, Some(prev)) => prev + dt.unwrap_or(nominal),
            (None, None) => 0.0,
        };
        let tactile = match tactile.filter(|t| !t.is_none()) {
            Some(t) => Some(tactile_sample(t, now)?),
            None => None,
        };
        *last = Some(now);
        drop(last);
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

    /// The controller's tolerance on `| |q| - 1 |` for `ee_in_base` (1e-6), applied to a
    /// quaternion's norm and to a matrix's per-axis equivalent norm alike.
    #[classattr]
    #[allow(non_snake_case)]
    fn UNIT_QUATERNION_TOLERANCE() -> f64 {
        tacflow_control::placing::UNIT_QUATERNION_TOLERANCE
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

/// The variant name of an enum value: its `Debug` text up to the first field.
fn kind<T: std::fmt::Debug>(x: &T) -> String {
    let d = format!("{x:?}");
    d.split(|c: char| !c.is_alphanumeric())
        .next()
        .unwrap_or_default()
        .to_string()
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
    /// The stop reason's kind, the Rust `StopReason` variant (e.g. "NonUnitRotation",
    /// "StaleFt", "StaleTactile"), or None.
    #[getter]
    fn stop_kind(&self) -> Option<String> {
        self.inner.stop.map(|s| kind(&s))
    }
    /// Why this step's tactile sample was refused (not used), in words, or None.
    #[getter]
    fn refused(&self) -> Option<String> {
        self.inner.refused.map(|r| r.to_string())
    }
    /// The refusal's kind, the Rust `SampleRefusal` variant ("FromTheFuture", "Stale",
    /// "OutOfOrder", "NotUsable", "Implausible", "Frozen"), or None.
    #[getter]
    fn refused_kind(&self) -> Option<String> {
        self.inner.refused.map(|r| kind(&r))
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
        d.set_item("stop_kind", self.stop_kind())?;
        d.set_item("refused", self.refused())?;
        d.set_item("refused_kind", self.refused_kind())?;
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
