//! Wrong tokens, counted per client address: after a few within a minute, that
//! address's token attempts are refused for a while, so that guessing the token costs
//! time and not only requests. The table is bounded, so that a client with many
//! addresses cannot grow it.

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The client's address, put on each request by the listener.
#[derive(Debug, Clone, Copy)]
pub struct PeerAddr(pub SocketAddr);

/// Wrong tokens an address may send within [`WINDOW`] before it is locked out.
pub const MAX_WRONG: u32 = 5;
/// The window the wrong tokens are counted in.
pub const WINDOW: Duration = Duration::from_secs(60);
/// How long a locked-out address's token attempts are refused.
pub const LOCKOUT: Duration = Duration::from_secs(60);
/// Addresses remembered at most.
const MAX_ADDRESSES: usize = 4096;

#[derive(Debug, Clone, Copy)]
struct Record {
    wrong: u32,
    since: Instant,
    locked_until: Option<Instant>,
}

impl Record {
    fn expired(&self, now: Instant) -> bool {
        now.duration_since(self.since) >= WINDOW && self.locked_until.is_none_or(|until| now >= until)
    }
}

/// What a wrong token led to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Counted; the address may try again.
    Counted,
    /// This one locked the address out, for this long.
    LockedOut(Duration),
}

#[derive(Debug, Default)]
pub struct Throttle {
    records: Mutex<HashMap<IpAddr, Record>>,
}

impl Throttle {
    /// How much longer the address's token attempts are refused, if they are.
    pub fn locked(&self, ip: IpAddr, now: Instant) -> Option<Duration> {
        let records = self.records.lock().unwrap_or_else(|e| e.into_inner());
        let until = records.get(&ip)?.locked_until?;
        (now < until).then(|| until - now)
    }

    /// Counts a wrong token from the address.
    pub fn wrong(&self, ip: IpAddr, now: Instant) -> Verdict {
        let mut records = self.records.lock().unwrap_or_else(|e| e.into_inner());
        if records.len() >= MAX_ADDRESSES && !records.contains_key(&ip) {
            records.retain(|_, r| !r.expired(now));
            if records.len() >= MAX_ADDRESSES {
                // Still full of live records: the oldest goes.
                if let Some(oldest) = records.iter().min_by_key(|(_, r)| r.since).map(|(ip, _)| *ip) {
                    records.remove(&oldest);
                }
            }
        }
        let record = records.entry(ip).or_insert(Record {
            wrong: 0,
            since: now,
            locked_until: None,
        });
        if record.expired(now) {
            *record = Record {
                wrong: 0,
                since: now,
                locked_until: None,
            };
        }
        record.wrong += 1;
        if record.wrong >= MAX_WRONG && record.locked_until.is_none_or(|until| now >= until) {
            record.locked_until = Some(now + LOCKOUT);
            record.since = now;
            record.wrong = 0;
            return Verdict::LockedOut(LOCKOUT);
        }
        Verdict::Counted
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.records.lock().map(|r| r.len()).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ip(n: u32) -> IpAddr {
        IpAddr::from(std::net::Ipv4Addr::from(0x0a00_0000 + n))
    }

    #[test]
    fn the_fifth_wrong_token_in_a_minute_locks_the_address_out_for_a_minute() {
        let t = Throttle::default();
        let start = Instant::now();
        for i in 0..MAX_WRONG - 1 {
            assert_eq!(
                t.wrong(ip(1), start + Duration::from_secs(u64::from(i))),
                Verdict::Counted
            );
            assert_eq!(t.locked(ip(1), start + Duration::from_secs(u64::from(i))), None);
        }
        assert_eq!(
            t.wrong(ip(1), start + Duration::from_secs(10)),
            Verdict::LockedOut(LOCKOUT)
        );
        assert_eq!(
            t.locked(ip(1), start + Duration::from_secs(40)),
            Some(Duration::from_secs(30))
        );
        // Another address is not held by it.
        assert_eq!(t.locked(ip(2), start + Duration::from_secs(40)), None);
        // After the lockout, the address starts afresh.
        assert_eq!(t.locked(ip(1), start + Duration::from_secs(71)), None);
        assert_eq!(t.wrong(ip(1), start + Duration::from_secs(200)), Verdict::Counted);
    }

    #[test]
    fn wrong_tokens_spread_over_more_than_a_minute_never_lock_out() {
        let t = Throttle::default();
        let start = Instant::now();
        for i in 0..20u64 {
            assert_eq!(
                t.wrong(ip(1), start + Duration::from_secs(i * 20)),
                Verdict::Counted,
                "at {i}"
            );
        }
    }

    #[test]
    fn many_addresses_do_not_grow_the_table_past_its_bound() {
        let t = Throttle::default();
        let now = Instant::now();
        for n in 0..(MAX_ADDRESSES as u32 + 500) {
            t.wrong(ip(n), now);
        }
        assert!(t.len() <= MAX_ADDRESSES, "{}", t.len());
    }
}
