//! Signed-in browsers: a random session for each sign-in, ending at its expiry or
//! at sign-out. The table is bounded: when it is full, the expired sessions go,
//! then the one nearest its end.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Sessions held at most (one per browser that signed in).
const MAX_SESSIONS: usize = 1024;

#[derive(Debug)]
pub struct Sessions {
    lifetime: Duration,
    table: Mutex<HashMap<String, Instant>>,
}

impl Sessions {
    pub fn new(lifetime: Duration) -> Sessions {
        Sessions {
            lifetime,
            table: Mutex::default(),
        }
    }

    pub fn lifetime(&self) -> Duration {
        self.lifetime
    }

    fn table(&self) -> std::sync::MutexGuard<'_, HashMap<String, Instant>> {
        self.table.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A new session, valid for the lifetime from `now`.
    pub fn issue(&self, now: Instant) -> std::io::Result<String> {
        let mut key = [0u8; 32];
        getrandom::fill(&mut key).map_err(|e| std::io::Error::other(format!("no random session: {e}")))?;
        let id: String = key.iter().map(|b| format!("{b:02x}")).collect();
        let mut table = self.table();
        if table.len() >= MAX_SESSIONS {
            table.retain(|_, ends| *ends > now);
        }
        if table.len() >= MAX_SESSIONS {
            if let Some(nearest) = table.iter().min_by_key(|(_, ends)| **ends).map(|(id, _)| id.clone()) {
                table.remove(&nearest);
            }
        }
        table.insert(id.clone(), now + self.lifetime);
        Ok(id)
    }

    /// Whether `given` is a session that has not ended. (The table's keys are
    /// hashed with a random key, so a lookup's time says nothing of how much of a
    /// guess was right.)
    pub fn valid(&self, given: &str, now: Instant) -> bool {
        let mut table = self.table();
        match table.get(given) {
            Some(ends) if *ends > now => true,
            Some(_) => {
                table.remove(given);
                false
            }
            None => false,
        }
    }

    /// Ends a session (sign-out).
    pub fn end(&self, given: &str) {
        self.table().remove(given);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_sign_in_has_its_own_session_that_ends_at_expiry_or_sign_out() {
        let sessions = Sessions::new(Duration::from_secs(60));
        let t0 = Instant::now();
        let a = sessions.issue(t0).unwrap();
        let b = sessions.issue(t0).unwrap();
        assert_ne!(a, b);
        assert_eq!(a.len(), 64);
        assert!(sessions.valid(&a, t0 + Duration::from_secs(59)));
        assert!(!sessions.valid(&a, t0 + Duration::from_secs(60)), "expired");
        assert!(!sessions.valid(&a, t0), "and gone once found expired");
        sessions.end(&b);
        assert!(!sessions.valid(&b, t0), "signed out");
        assert!(!sessions.valid("", t0));
    }

    #[test]
    fn the_table_never_grows_past_its_bound() {
        let sessions = Sessions::new(Duration::from_secs(60));
        let t0 = Instant::now();
        let first = sessions.issue(t0).unwrap();
        for i in 0..MAX_SESSIONS + 10 {
            sessions.issue(t0 + Duration::from_millis(i as u64 + 1)).unwrap();
        }
        assert!(sessions.table().len() <= MAX_SESSIONS);
        assert!(!sessions.valid(&first, t0), "the one nearest its end went first");
    }
}
