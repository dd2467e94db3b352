//! `Contact`: a sole fixed to the ground (6). Not a task of the stack but the
//! constraint that resolves the free-flyer: `J_c v = 0` gives
//! `v = S q̇` with `S = [−J_c,base⁻¹ J_c,joints ; I]` (docs/architecture.md, "Conventions").

use nalgebra::{DMatrix, Matrix6, Matrix6xX};

use super::frame_task::evaluate_frame;
use super::{TaskEval, TaskFunction};
use crate::model::se3::{matrix_to_quaternion, Se3};
use crate::model::{forward_kinematics, Data, FrameId, Kinematics, Model, ModelError};

/// Placement of a contact frame.
#[derive(Debug, Clone)]
pub struct Contact {
    /// The sole frame.
    pub frame: FrameId,
}

impl TaskFunction for Contact {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Contact
    }

    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        evaluate_frame(kin, self.frame, true, true, scratch, out);
    }
}

/// The free-flyer elimination through a contact: `K = J_c,base⁻¹ J_c,joints`
/// (6 × n), so that `v = [−K q̇; q̇]` keeps the contact frame still.
///
/// `jc` is the contact's 6×nv frame Jacobian; the free-flyer must be joint 1
/// (velocity columns 0..6).
pub fn free_flyer_elimination(jc: &Matrix6xX<f64>, k: &mut DMatrix<f64>) -> Result<(), ModelError> {
    let base: Matrix6<f64> = jc.fixed_columns::<6>(0).into_owned();
    let lu = base.lu();
    let n = jc.ncols() - 6;
    let joints = jc.columns(6, n);
    k.copy_from(&joints);
    if lu.solve_mut(k) {
        Ok(())
    } else {
        Err(ModelError::InvalidJoint {
            joint: "root_joint".into(),
            problem: "contact Jacobian is singular in the free-flyer".into(),
        })
    }
}

/// Projects a task Jacobian `J` (rows × nv) onto the actuated joints:
/// `J S = J_joints − J_base K` (rows × n).
pub fn reduce_jacobian(j: &DMatrix<f64>, k: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let n = k.ncols();
    let m = j.nrows();
    // column-major: out[:, c] = J[:, 6 + c] − Σ_b J[:, b] K[b, c]
    let (js, ks) = (j.as_slice(), k.as_slice());
    let os = out.as_mut_slice();
    for c in 0..n {
        let dst = &mut os[c * m..c * m + m];
        dst.copy_from_slice(&js[(6 + c) * m..(7 + c) * m]);
        for b in 0..6 {
            let kb = ks[c * 6 + b];
            if kb != 0.0 {
                let src = &js[b * m..b * m + m];
                for (o, s) in dst.iter_mut().zip(src) {
                    *o -= s * kb;
                }
            }
        }
    }
}

/// The world placement of the free-flyer that puts the contact frame at
/// `contact` given the joint angles of `q` (written into `q`).
pub fn place_free_flyer(
    model: &Model,
    pool: &super::Pool,
    data: &mut Data,
    q: &mut [f64],
    contact: &Se3,
) -> Result<(), ModelError> {
    q[0..3].copy_from_slice(&[0.0; 3]);
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let kin = forward_kinematics(model, data, q)?;
    let local = kin.frame_placement(pool.contacts[0].contact.frame);
    let base = contact.compose(&local.inverse());
    q[0..3].copy_from_slice(base.translation.as_slice());
    q[3..7].copy_from_slice(&matrix_to_quaternion(&base.rotation));
    Ok(())
}
