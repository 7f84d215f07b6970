//! The whole state on one integrator (`integrator.coupling = "coupled"`): the integrators
//! work on fixed-size vectors, so the coupled stepper is one of sixteen sizes, `8 + 7 n`
//! components for `n` = 1 to [`MAX_THRUSTERS`] channels, chosen once per run. The error norm
//! is then over exactly the layout's components (a padded vector would dilute the
//! root-mean-square error of [`crate::integrators`] with zeros).

use nalgebra::SVector;

use super::model::{Held, Layout, MAX_THRUSTERS, State, state_len};
use super::stepping::Stepper;
use crate::integrators::{IntegrationError, Stats, Tolerances};
use crate::scenario::IntegratorParams;

macro_rules! coupled_stepper {
    ($($n:literal => $variant:ident),* $(,)?) => {
        /// One integrator of the whole state, of the layout's size.
        #[derive(Clone)]
        pub(super) enum CoupledStepper {
            $(
                #[doc = concat!("For ", stringify!($n), " channels.")]
                $variant(Stepper<{ state_len($n) }>),
            )*
        }

        impl CoupledStepper {
            /// A stepper for `layout` with relative tolerance `ip.rtol`, the absolute
            /// tolerances `atol` (the layout's components of it), the largest step
            /// `max_step_s` and at most `max_steps` steps per call.
            pub(super) fn new(
                layout: Layout,
                ip: &IntegratorParams,
                atol: &State,
                max_step_s: f64,
                max_steps: u64,
            ) -> Self {
                match layout.channels() {
                    $(
                        $n => {
                            let mut tol = Tolerances::<{ state_len($n) }>::uniform(ip.rtol, 0.0);
                            tol.atol = SVector::from_fn(|i, _| atol[i]);
                            tol.max_step_s = max_step_s;
                            tol.max_steps = max_steps;
                            Self::$variant(Stepper::new(ip, tol))
                        }
                    )*
                    n => unreachable!("{n} channels: the layout has 1 to {MAX_THRUSTERS}"),
                }
            }

            /// Advances the first `8 + 7 n` components of `y` from `ta_s` to `tb_s` under
            /// `sys`, after a discontinuity of the right-hand side at `ta_s`.
            pub(super) fn advance(
                &mut self,
                sys: &Held<'_>,
                ta_s: f64,
                tb_s: f64,
                y: &mut State,
            ) -> Result<(), IntegrationError> {
                match self {
                    $(
                        Self::$variant(st) => {
                            let mut z = SVector::<f64, { state_len($n) }>::from_fn(|i, _| y[i]);
                            st.discontinuity();
                            st.advance(sys, ta_s, tb_s, &mut z)?;
                            y.fixed_rows_mut::<{ state_len($n) }>(0).copy_from(&z);
                            Ok(())
                        }
                    )*
                }
            }

            /// Counters so far.
            pub(super) fn stats(&self) -> Stats {
                match self {
                    $(Self::$variant(st) => st.stats(),)*
                }
            }
        }
    };
}

coupled_stepper!(
    1 => C1, 2 => C2, 3 => C3, 4 => C4, 5 => C5, 6 => C6, 7 => C7, 8 => C8,
    9 => C9, 10 => C10, 11 => C11, 12 => C12, 13 => C13, 14 => C14, 15 => C15, 16 => C16,
);

const _: () = assert!(MAX_THRUSTERS == 16, "coupled_stepper! lists one variant per channel count");
