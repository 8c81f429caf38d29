//! Parameter pacing: PARAM_REQUEST_LIST answered over time (bounded
//! jobs), PARAM_SET echoed, and changes made elsewhere announced.

use super::*;

impl Link {
    /// The parameters whose values changed since the last call, but for
    /// those this link's PARAM_SET has echoed already.
    pub(super) fn params_changed(
        &self,
        sim: &SimHandle,
    ) -> Vec<crate::service::params::ParamValue> {
        let now = sim.params.borrow().clone();
        let mut st = self.lock_state();
        let Some(seen) = st.params_seen.replace(now.clone()) else {
            return Vec::new();
        };
        if Arc::ptr_eq(&seen, &now) {
            return Vec::new();
        }
        let mut out = Vec::new();
        for (old, new) in seen.iter().zip(now.iter()) {
            // NaN-safe: a value that stays NaN is no change
            if old.value.to_bits() == new.value.to_bits() {
                continue;
            }
            if let Some(i) = st
                .params_echoed
                .iter()
                .position(|(n, v)| *n == new.name && v.to_bits() == new.value.to_bits())
            {
                st.params_echoed.swap_remove(i);
                continue;
            }
            out.push(new.clone());
        }
        st.params_echoed.clear();
        out
    }

    /// PARAM_SET: the echo (PARAM_VALUE) on success; on refusal the
    /// current value and a PARAM_ERROR, so no set goes unanswered.
    pub(super) async fn param_set(
        &self,
        sim: &SimHandle,
        m: params::ParamSetIn,
        src_sys: u8,
        src_comp: u8,
        from: SocketAddr,
    ) {
        let name = params::param_name(&m.param_id);
        let Some(kind) = crate::service::params::kind_of(&name) else {
            self.text(
                crate::sim::vehicle::Severity::Warning,
                &format!("param {} unknown", name.escape_debug()),
                from,
            )
            .await;
            let e = params::param_error(
                -1,
                &m.param_id,
                MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                src_sys,
                src_comp,
            );
            self.reply(&e, from).await;
            return;
        };
        let refused = |cur: &crate::service::params::ParamValue, kind| {
            params::param_error(cur.index as i16, &m.param_id, kind, src_sys, src_comp)
        };
        if !params::valid_param_type(m.param_type) {
            if let Some(cur) = sim.param_by_name(&name).await {
                self.text(
                    crate::sim::vehicle::Severity::Warning,
                    &format!(
                        "param {name}: param_type {} is not a MAV_PARAM_TYPE",
                        m.param_type
                    ),
                    from,
                )
                .await;
                self.reply(&params::param_value_msg(&cur), from).await;
                let e = refused(&cur, MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED);
                self.reply(&e, from).await;
            }
            return;
        }
        let v = params::param_set_value(m.param_value, m.param_type, kind);
        match sim.param_set(&name, v).await {
            Ok(p) => {
                self.lock_state().params_echoed.push((p.name, p.value));
                self.broadcast(&params::param_value_msg(&p)).await
            }
            Err(ParamError::Refused(cur, why)) => {
                self.text(crate::sim::vehicle::Severity::Warning, &why, from)
                    .await;
                self.reply(&params::param_value_msg(&cur), from).await;
                let kind = if cur.name == "MAV_SYS_ID" {
                    MavParamError::MAV_PARAM_ERROR_READ_ONLY
                } else {
                    MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                };
                self.reply(&refused(&cur, kind), from).await;
            }
            Err(ParamError::Unknown) => {}
        }
    }

    /// PARAM_REQUEST_LIST: queued and sent at [`PARAMS_PER_TICK`] per tick;
    /// a request from a peer whose list is still being sent is coalesced
    /// with it, and at most [`MAX_PARAM_JOBS`] lists are in flight.
    pub(super) async fn param_list_request(&self, sim: &SimHandle, from: SocketAddr) {
        {
            let st = self.lock_state();
            if st.param_jobs.iter().any(|j| j.to == from) || st.param_jobs.len() >= MAX_PARAM_JOBS {
                drop(st);
                let n = self
                    .stats
                    .param_lists_coalesced
                    .fetch_add(1, Ordering::Relaxed)
                    + 1;
                tracing::debug!(link = self.name, %from, coalesced = n, "PARAM_REQUEST_LIST coalesced");
                return;
            }
        }
        let values = sim.param_list().await;
        let mut st = self.lock_state();
        if !st.param_jobs.iter().any(|j| j.to == from) && st.param_jobs.len() < MAX_PARAM_JOBS {
            st.param_jobs.push(ParamJob {
                to: from,
                values,
                next: 0,
            });
        }
    }

    /// Sends the next PARAM_VALUEs of every queued list.
    pub(super) async fn param_jobs_tick(&self) {
        let batch: Vec<(SocketAddr, Vec<crate::service::params::ParamValue>)> = {
            let mut st = self.lock_state();
            if st.param_jobs.is_empty() {
                return;
            }
            let out = st
                .param_jobs
                .iter_mut()
                .map(|j| {
                    let end = (j.next + PARAMS_PER_TICK).min(j.values.len());
                    let part = j.values[j.next..end].to_vec();
                    j.next = end;
                    (j.to, part)
                })
                .collect();
            st.param_jobs.retain(|j| j.next < j.values.len());
            out
        };
        for (to, values) in batch {
            for p in values {
                self.reply(&params::param_value_msg(&p), to).await;
            }
        }
    }
}
