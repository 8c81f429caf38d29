//! Telemetry scheduling: which stream is due at what (simulated or wall)
//! time, its rate as SET_MESSAGE_INTERVAL sets it, and to whom it goes.

use super::*;

/// The period of a stream at `hz` (None: disabled).
pub(super) fn period(hz: f64) -> Option<Duration> {
    (hz > 0.0).then(|| Duration::from_secs_f64(1.0 / hz))
}

/// A stream's new period under SET_MESSAGE_INTERVAL: None = back to its
/// default, Some(None) = disabled, Some(Some(s)) = every `s` seconds
/// (within 1 ms .. a day).
pub(super) fn interval(default: Option<Duration>, iv: Option<Option<f64>>) -> Option<Duration> {
    match iv {
        None => default,
        Some(None) => None,
        Some(Some(secs)) => Some(Duration::from_secs_f64(secs.clamp(0.001, 86_400.0))),
    }
}

/// How far (simulated time) a stream may fall behind its schedule and
/// still catch up, one message a telemetry step: at a speed factor a step
/// can span more than a fast stream's period, which would otherwise lose
/// the rest of it.
const CATCH_UP: Duration = Duration::from_millis(250);

/// Whether a stream whose next message is due at `next` sends at `now`,
/// and its next time: one period on, or a period from now when it fell
/// further behind than it can catch up (a stalled host) or the clock went
/// back (the simulation restarted).
pub(super) fn due(next: &mut Instant, p: Duration, now: Instant) -> bool {
    if *next > now + p {
        *next = now;
    }
    if now < *next {
        return false;
    }
    *next = if now.duration_since(*next) > p.max(CATCH_UP) {
        now + p
    } else {
        *next + p
    };
    true
}

impl Link {
    /// What is due: retries, parameter and log downloads (FTP's bursts at
    /// `ftp_now`, the link's clock), and the streams whose period has come
    /// in simulated time.
    pub(super) async fn telemetry_step(&self, sim: &SimHandle, ftp_now: Instant) {
        // state changes (arming, mode, landed state) wait for the next 1 Hz
        // HEARTBEAT, as PX4's stream does: MAVSDK's offboard plugin stops
        // its setpoints on a heartbeat that is not Offboard between its
        // first setpoint and start(), so an extra one sent on arming makes
        // its published offboard examples fail
        let s = sim.snapshot();
        let now = self.stream_base + Duration::from_secs_f64(s.time_s.max(0.0));
        *self.stream_now.lock().unwrap_or_else(|e| e.into_inner()) = now;
        for p in self.params_changed(sim) {
            self.broadcast(&params::param_value_msg(&p)).await;
        }
        self.mission_retry().await;
        self.param_jobs_tick().await;
        self.log_jobs_tick().await;
        self.ftp_tick(ftp_now).await;
        let due: Vec<u32> = {
            let mut st = self.lock_state();
            st.streams
                .iter_mut()
                .filter_map(|s| {
                    let p = s.period?;
                    Some(s.id).filter(|_| due(&mut s.next, p, now))
                })
                .collect()
        };
        if due.is_empty() {
            return;
        }
        for id in due {
            for m in self.messages(id, &s) {
                self.broadcast(&m).await;
            }
        }
    }

    /// Telemetry on the wall clock: every 5 ms of simulated time (every
    /// 1-5 ms of wall time), and each event at once. The streams keep
    /// simulated time (at speed 4 a 1 Hz stream is four a wall second), as
    /// PX4's SITL does: a script that times itself on time_boot_ms sees the
    /// same samples at any speed. The 1 ms floor caps a stream at 1,000 a
    /// wall second at high speed factors.
    pub(super) async fn telemetry_loop(self: Arc<Self>, sim: SimHandle) {
        let mut events = sim.events.subscribe();
        let tick_s = (0.005 / sim.speed.max(1e-3)).clamp(0.001, 0.005);
        let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_s));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    self.telemetry_step(&sim, Instant::now()).await;
                }
                ev = events.recv() => {
                    match ev {
                        Ok(e) => self.send_event(&sim, e).await,
                        Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                        Err(_) => break,
                    }
                }
            }
        }
    }

    /// Telemetry on a lockstep clock: each time the clock has moved, the
    /// events of the steps taken, then what is due at the new simulated
    /// time; then the link reports the tick handled. Nothing is sent in
    /// between but answers to requests.
    pub(super) async fn lockstep_telemetry_loop(self: Arc<Self>, sim: SimHandle) {
        let Some(l) = &self.lockstep else { return };
        let (handled, mut settle) = (l.handled.clone(), l.settle.clone());
        let base = l.base;
        let mut events = sim.events.subscribe();
        while settle.changed().await.is_ok() {
            let target = *settle.borrow_and_update();
            loop {
                match events.try_recv() {
                    Ok(e) => self.send_event(&sim, e).await,
                    Err(tokio::sync::broadcast::error::TryRecvError::Lagged(_)) => continue,
                    Err(_) => break,
                }
            }
            let now = base + Duration::from_secs_f64(sim.snapshot().time_s.max(0.0));
            if let Ok(mut n) = l.now.lock() {
                *n = now;
            }
            self.telemetry_step(&sim, self.clock_now()).await;
            handled.store(target, Ordering::Release);
        }
    }

    pub(super) fn set_interval(&self, id: u32, iv: Option<Option<f64>>) -> bool {
        let mut st = match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        };
        match st.streams.iter_mut().find(|s| s.id == id) {
            Some(s) => {
                s.period = interval(s.default, iv);
                s.next = *self.stream_now.lock().unwrap_or_else(|e| e.into_inner());
                true
            }
            None => false,
        }
    }

    /// Telemetry message(s) `id` for a snapshot; SYSTEM_TIME carries the
    /// host's Unix time (the only wall-clock value on the wire).
    pub(super) fn messages(
        &self,
        id: u32,
        snap: &crate::sim::vehicle::Snapshot,
    ) -> Vec<MavMessage> {
        if id == SYSTEM_TIME_DATA::ID {
            // on a lockstep clock a fixed epoch plus simulated time, so that
            // two runs send the same bytes
            let unix_us = if self.lockstep.is_some() {
                LOCKSTEP_EPOCH_US + (snap.time_s * 1e6) as u64
            } else {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_micros() as u64)
                    .unwrap_or(0)
            };
            return vec![telemetry::system_time(snap, unix_us)];
        }
        telemetry::telemetry(id, snap, &self.home, &self.ident())
    }

    /// The link's clock for stream schedules: the wall clock, or on a
    /// lockstep clock the simulated time since the link started.
    pub(super) fn clock_now(&self) -> Instant {
        match &self.lockstep {
            Some(l) => match l.now.lock() {
                Ok(n) => *n,
                Err(p) => *p.into_inner(),
            },
            None => Instant::now(),
        }
    }

    /// Where message `id` is streamed: identified peers (HEARTBEAT: every
    /// peer) and the default target.
    pub(super) fn targets(&self, id: u32) -> Vec<SocketAddr> {
        let mut v = self
            .lock_state()
            .peers
            .targets(Instant::now(), id == HEARTBEAT_DATA::ID);
        if let Some(d) = self.default_target {
            if !v.contains(&d) {
                v.push(d);
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_is_due_once_a_period_and_catches_up_without_a_burst() {
        let t0 = Instant::now();
        let p = Duration::from_millis(100);
        let mut next = t0;
        let ms = |m| t0 + Duration::from_millis(m);
        assert!(due(&mut next, p, t0));
        assert_eq!(next, ms(100));
        assert!(!due(&mut next, p, ms(99)));
        assert!(due(&mut next, p, ms(130)));
        assert_eq!(next, ms(200), "on schedule: a period on from the last");
        // a step spanning two periods: caught up one message a step
        assert!(due(&mut next, p, ms(390)));
        assert_eq!(next, ms(300));
        assert!(due(&mut next, p, ms(395)));
        assert_eq!(next, ms(400));
        assert!(!due(&mut next, p, ms(399)));
        // far behind (a stalled host): one message, then a period from now
        assert!(due(&mut next, p, ms(2000)));
        assert_eq!(next, ms(2100));
        assert!(!due(&mut next, p, ms(2001)));
        // the clock went back (a restart): due again at once
        assert!(due(&mut next, p, ms(10)));
        assert_eq!(next, ms(110));
    }

    #[test]
    fn rates_become_periods_and_intervals_set_them() {
        assert_eq!(period(10.0), Some(Duration::from_millis(100)));
        assert_eq!(period(0.0), None);
        let d = period(4.0);
        assert_eq!(interval(d, None), d, "0 restores the default");
        assert_eq!(interval(d, Some(None)), None, "-1 disables");
        assert_eq!(
            interval(d, Some(Some(0.5))),
            Some(Duration::from_millis(500))
        );
        assert_eq!(interval(d, Some(Some(0.0))), Some(Duration::from_millis(1)));
        assert_eq!(
            interval(d, Some(Some(1e12))),
            Some(Duration::from_secs(86_400))
        );
        // every stream PX4 sends by default has a rate here
        for id in [0u32, 1, 30, 33, 245] {
            let (_, hz) = STREAMS.iter().find(|(s, _)| *s == id).copied().unwrap();
            assert!(period(hz).is_some(), "message {id}");
        }
    }
}
