//! Per-step `info` dicts built straight from a `Transition`, with interned keys.

use env_core::Transition;
use numpy::PyArray1;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The keys of a single env's `info`, in the order they are inserted (the stub lists them).
pub const INFO_KEYS: [&str; 18] = [
    "force_true",
    "force_estimate",
    "wrench_measured",
    "position_m",
    "progress",
    "time_s",
    "command_m_s",
    "normal_velocity_m_s",
    "reward_tracking",
    "reward_contact_loss",
    "reward_safety",
    "reward_unfinished",
    "in_nut_region",
    "camera_ticked",
    "frame_index",
    "normal_load_n",
    "nut_share",
    "slip_speed_m_s",
];

/// `info` of one transition: forces as float64 arrays, the rest as Python scalars.
pub fn transition_info<'py>(py: Python<'py>, t: &Transition) -> PyResult<Bound<'py, PyDict>> {
    let s = &t.scene;
    let d = PyDict::new(py);
    d.set_item(intern!(py, "force_true"), PyArray1::from_slice(py, &t.force_true))?;
    d.set_item(intern!(py, "force_estimate"), PyArray1::from_slice(py, &t.force_estimate))?;
    d.set_item(intern!(py, "wrench_measured"), PyArray1::from_slice(py, &s.wrench_measured))?;
    d.set_item(intern!(py, "position_m"), PyArray1::from_slice(py, &s.position_m))?;
    d.set_item(intern!(py, "progress"), s.progress)?;
    d.set_item(intern!(py, "time_s"), s.time_s)?;
    d.set_item(intern!(py, "command_m_s"), t.command_m_s)?;
    d.set_item(intern!(py, "normal_velocity_m_s"), s.normal_velocity_m_s)?;
    d.set_item(intern!(py, "reward_tracking"), t.reward_tracking)?;
    d.set_item(intern!(py, "reward_contact_loss"), t.reward_contact_loss)?;
    d.set_item(intern!(py, "reward_safety"), t.reward_safety)?;
    d.set_item(intern!(py, "reward_unfinished"), t.reward_unfinished)?;
    d.set_item(intern!(py, "in_nut_region"), s.in_nut_region)?;
    d.set_item(intern!(py, "camera_ticked"), s.camera_ticked)?;
    d.set_item(intern!(py, "frame_index"), s.frame_index)?;
    d.set_item(intern!(py, "normal_load_n"), s.contact.normal_load_n)?;
    d.set_item(intern!(py, "nut_share"), s.contact.nut_share)?;
    d.set_item(intern!(py, "slip_speed_m_s"), s.contact.slip_speed_m_s)?;
    Ok(d)
}
