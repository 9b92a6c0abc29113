//! The access token. A program sends `Authorization: Bearer TOKEN`; a browser opens
//! `/?token=TOKEN` once (or types it into the login form) and gets a session cookie
//! that every route accepts, the dashboard's files and streams included, so the
//! token leaves the address bar at once and never rides on a URL again.
//!
//! Each sign-in gets a session of its own (32 random bytes from the OS), which ends
//! at its expiry (`serve.session_lifetime_h`), at sign-out (`POST /logout`) or when
//! the server restarts ([`crate::session`]).
//!
//! Nothing before the token costs much: the login form's body is capped at a few
//! KiB and must arrive within seconds, and wrong tokens are throttled per client
//! address ([`crate::throttle`]).

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{Html, IntoResponse, Response};
use subtle::ConstantTimeEq;

use crate::api_error::{body_failure, ApiError, BodyFailure};
use crate::session::Sessions;
use crate::throttle::{PeerAddr, Throttle, Verdict, MAX_WRONG, WINDOW};

/// The session cookie's name over plain HTTP.
pub const COOKIE: &str = "monorange_session";
/// Its name under TLS: a browser takes a `__Host-` cookie only when it is `Secure`,
/// set by this host over HTTPS, for `Path=/` and no `Domain`, so no other site or
/// plain-HTTP page can plant or read one.
pub const SECURE_COOKIE: &str = "__Host-monorange_session";

/// The login form's body at most: a token, percent-encoded, and its field name.
pub const LOGIN_MAX_BODY_BYTES: usize = 4096;
/// How long the login form's body may take to arrive, at most (less when
/// `--body-timeout-s` says less).
pub const LOGIN_BODY_TIMEOUT: Duration = Duration::from_secs(5);

/// The token and the session key a server checks against.
#[derive(Clone)]
pub struct Auth {
    token: Option<String>,
    sessions: Arc<Sessions>,
    throttle: Arc<Throttle>,
    /// Served over TLS: the cookie is `Secure` and `__Host-`.
    secure: bool,
}

impl Auth {
    /// `None` or an empty token: every request is let through. A browser's
    /// sign-in lasts `session_lifetime`.
    pub fn new(token: Option<String>, session_lifetime: Duration) -> Auth {
        Auth {
            token: token.filter(|t| !t.is_empty()),
            sessions: Arc::new(Sessions::new(session_lifetime)),
            throttle: Arc::default(),
            secure: false,
        }
    }

    /// Cookies for a server behind TLS (`true`): `Secure`, under the `__Host-` name.
    pub fn secure(mut self, secure: bool) -> Auth {
        self.secure = secure;
        self
    }

    fn cookie_name(&self) -> &'static str {
        if self.secure {
            SECURE_COOKIE
        } else {
            COOKIE
        }
    }

    /// The `Set-Cookie` attributes every session cookie has.
    fn cookie_attributes(&self) -> &'static str {
        if self.secure {
            "HttpOnly; Secure; SameSite=Strict; Path=/"
        } else {
            "HttpOnly; SameSite=Strict; Path=/"
        }
    }

    pub fn required(&self) -> bool {
        self.token.is_some()
    }

    fn is_token(&self, given: &str) -> bool {
        self.token
            .as_deref()
            .is_some_and(|t| bool::from(t.as_bytes().ct_eq(given.as_bytes())))
    }

    fn is_session(&self, given: &str) -> bool {
        self.sessions.valid(given, Instant::now())
    }

    /// Whether a request's headers alone prove the token, as a program's
    /// `Authorization: Bearer` or a signed-in browser's session cookie: the rule
    /// for connections that are not routes of the API (the Foxglove WebSocket).
    pub fn admits(&self, headers: &HeaderMap) -> bool {
        !self.required()
            || bearer(headers).is_some_and(|t| self.is_token(t))
            || session_cookie(headers, self.cookie_name()).any(|c| self.is_session(c))
    }

    /// While the client's address is locked out for wrong tokens: the answer to any
    /// token it sends.
    fn locked_out(&self, peer: Option<PeerAddr>) -> Option<Response> {
        let wait = self.throttle.locked(peer?.0.ip(), Instant::now())?;
        Some(too_many_wrong(wait))
    }

    /// Counts a wrong token from the client; says so in the log when it locks the
    /// address out (the address, never the token).
    fn wrong_token(&self, peer: Option<PeerAddr>) {
        let Some(PeerAddr(addr)) = peer else { return };
        if let Verdict::LockedOut(for_how_long) = self.throttle.wrong(addr.ip(), Instant::now()) {
            eprintln!(
                "monorange: {MAX_WRONG} wrong tokens from {} within {} s: its token attempts are refused for {} s",
                addr.ip(),
                WINDOW.as_secs(),
                for_how_long.as_secs()
            );
        }
    }

    /// The `Set-Cookie` value that signs a browser in with a new session, or the
    /// answer when no random session can be had.
    fn sign_in(&self) -> Result<String, Response> {
        let id = self
            .sessions
            .issue(Instant::now())
            .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "failed", e.to_string()).into_response())?;
        let max_age = self.sessions.lifetime().as_secs();
        Ok(format!(
            "{}={id}; {}; Max-Age={max_age}",
            self.cookie_name(),
            self.cookie_attributes()
        ))
    }
}

/// `Authorization: Bearer X`, the scheme in any case (RFC 9110: schemes are
/// case-insensitive).
fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, rest) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
}

/// The values of the cookies called `name`.
fn session_cookie<'a>(headers: &'a HeaderMap, name: &'a str) -> impl Iterator<Item = &'a str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(move |kv| kv.trim().strip_prefix(name)?.strip_prefix('='))
}

/// `token=` of a query, percent-decoded.
pub fn query_token(query: Option<&str>) -> Option<String> {
    form_urlencoded::parse(query?.as_bytes())
        .find(|(k, _)| k == "token")
        .map(|(_, v)| v.into_owned())
}

/// What a request proves.
enum Presented {
    Nothing,
    Session,
    /// The token itself, in the query of a page a browser opened.
    QueryToken,
    Bearer,
    Wrong,
}

fn presented(auth: &Auth, req: &Request) -> Presented {
    if let Some(given) = bearer(req.headers()) {
        return if auth.is_token(given) {
            Presented::Bearer
        } else {
            Presented::Wrong
        };
    }
    if session_cookie(req.headers(), auth.cookie_name()).any(|c| auth.is_session(c)) {
        return Presented::Session;
    }
    match query_token(req.uri().query()) {
        Some(given) if auth.is_token(&given) => Presented::QueryToken,
        Some(_) => Presented::Wrong,
        None => Presented::Nothing,
    }
}

/// Lets a request through when no token is set, or when it proves it has it. A
/// dashboard opened with the token in its query is sent on to `/` without it,
/// signed in by the cookie.
pub async fn require_token(State(auth): State<Auth>, req: Request, next: Next) -> Response {
    if !auth.required() {
        return next.run(req).await;
    }
    let peer = req.extensions().get::<PeerAddr>().copied();
    let presented = presented(&auth, &req);
    if matches!(presented, Presented::Bearer | Presented::QueryToken | Presented::Wrong) {
        if let Some(refused) = auth.locked_out(peer) {
            return refused;
        }
    }
    if matches!(presented, Presented::Wrong) {
        auth.wrong_token(peer);
    }
    match presented {
        Presented::Bearer | Presented::Session => next.run(req).await,
        // The token in the address only opens the dashboard: a browser's first
        // `GET /`, sent on to `/` without it. Anywhere else it would ride on links,
        // logs and history, and a redirect could be steered off this server.
        Presented::QueryToken if opens_the_dashboard(&req) => {
            let location = "/".to_string();
            let cookie = match auth.sign_in() {
                Ok(c) => c,
                Err(failed) => return failed,
            };
            (
                StatusCode::SEE_OTHER,
                [
                    (header::SET_COOKIE, cookie),
                    (header::LOCATION, location),
                    (header::CACHE_CONTROL, "no-store".to_string()),
                ],
            )
                .into_response()
        }
        Presented::QueryToken => ApiError::new(
            StatusCode::UNAUTHORIZED,
            "token_in_query",
            "a token in the address is taken only to open the dashboard (GET /?token=TOKEN): \
             send 'Authorization: Bearer TOKEN'",
        )
        .into_response(),
        Presented::Nothing if opens_the_dashboard(&req) => login_page(StatusCode::UNAUTHORIZED),
        Presented::Nothing | Presented::Wrong => ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "send the server's token as 'Authorization: Bearer TOKEN', or open /?token=TOKEN in a browser",
        )
        .into_response(),
    }
}

/// `GET /`, exactly: the one request that may carry the token in its address, and
/// the one that gets the login form rather than JSON.
fn opens_the_dashboard(req: &Request) -> bool {
    req.method() == Method::GET && req.uri().path() == "/"
}

fn login_page(status: StatusCode) -> Response {
    (status, Html(include_str!("../static/login.html"))).into_response()
}

/// 429 with `Retry-After`, for an address locked out by its wrong tokens.
fn too_many_wrong(wait: Duration) -> Response {
    let seconds = wait.as_secs().max(1);
    let error = ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        "too_many_wrong_tokens",
        format!("too many wrong tokens from this address: try again in {seconds} s"),
    );
    ([(header::RETRY_AFTER, seconds.to_string())], error).into_response()
}

/// `POST /login` with the form's `token` field: the cookie and the dashboard, or the
/// form again. Its body is small and must come soon: a declared length over
/// [`LOGIN_MAX_BODY_BYTES`] is refused before a byte is read, and the route's
/// deadline ends a body that trickles.
pub async fn login(State(auth): State<Auth>, req: Request) -> Response {
    let peer = req.extensions().get::<PeerAddr>().copied();
    if let Some(refused) = auth.locked_out(peer) {
        return refused;
    }
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > LOGIN_MAX_BODY_BYTES as u64) {
        return login_too_large();
    }
    let body = match axum::body::to_bytes(req.into_body(), LOGIN_MAX_BODY_BYTES).await {
        Ok(body) => body,
        Err(e) => return login_body_error(e),
    };
    let given = form_urlencoded::parse(&body)
        .find(|(k, _)| k == "token")
        .map(|(_, v)| v.into_owned());
    match given {
        Some(t) if !auth.required() || auth.is_token(&t) => match auth.sign_in() {
            Ok(cookie) => (
                StatusCode::SEE_OTHER,
                [(header::SET_COOKIE, cookie), (header::LOCATION, "/".to_string())],
            )
                .into_response(),
            Err(failed) => failed,
        },
        Some(_) => {
            auth.wrong_token(peer);
            login_page(StatusCode::UNAUTHORIZED)
        }
        None => login_page(StatusCode::UNAUTHORIZED),
    }
}

/// `POST /logout`: the browser's session ends and its cookie is cleared; on to the
/// sign-in form.
pub async fn logout(State(auth): State<Auth>, headers: HeaderMap) -> Response {
    for given in session_cookie(&headers, auth.cookie_name()) {
        auth.sessions.end(given);
    }
    (
        StatusCode::SEE_OTHER,
        [
            (
                header::SET_COOKIE,
                format!("{}=; {}; Max-Age=0", auth.cookie_name(), auth.cookie_attributes()),
            ),
            (header::LOCATION, "/".to_string()),
        ],
    )
        .into_response()
}

fn login_too_large() -> Response {
    ApiError::new(
        StatusCode::PAYLOAD_TOO_LARGE,
        "too_large",
        format!("the login form takes at most {LOGIN_MAX_BODY_BYTES} bytes"),
    )
    .into_response()
}

/// A login body that was too slow, too large or cut off.
fn login_body_error(e: axum::Error) -> Response {
    match body_failure(e) {
        BodyFailure::TooSlow => ApiError::new(
            StatusCode::REQUEST_TIMEOUT,
            "body_timeout",
            "the login form did not arrive in time",
        )
        .into_response(),
        BodyFailure::TooLarge => login_too_large(),
        BodyFailure::Unreadable => {
            ApiError::bad_request("bad_body", "the login form could not be read").into_response()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOUR: Duration = Duration::from_secs(3600);

    fn headers(pairs: &[(header::HeaderName, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.append(k, v.parse().unwrap());
        }
        h
    }

    #[test]
    fn the_bearer_scheme_is_case_insensitive() {
        for value in ["Bearer s", "bearer s", "BEARER s"] {
            assert_eq!(bearer(&headers(&[(header::AUTHORIZATION, value)])), Some("s"));
        }
        assert_eq!(bearer(&headers(&[(header::AUTHORIZATION, "Basic s")])), None);
    }

    #[test]
    fn query_tokens_are_percent_decoded() {
        assert_eq!(query_token(Some("a=1&token=a%2Bb%2F%3D")).as_deref(), Some("a+b/="));
        assert_eq!(query_token(Some("a=1")), None);
        assert_eq!(query_token(None), None);
    }

    #[test]
    fn the_session_cookie_is_found_among_others() {
        let h = headers(&[(header::COOKIE, "x=1; monorange_session=abc; y=2")]);
        assert_eq!(session_cookie(&h, COOKIE).collect::<Vec<_>>(), ["abc"]);
        assert_eq!(session_cookie(&h, SECURE_COOKIE).count(), 0);
    }

    #[test]
    fn headers_admit_with_the_token_or_the_session_only() {
        let auth = Auth::new(Some("s3cret".into()), HOUR);
        let session = auth.sessions.issue(Instant::now()).unwrap();
        let cookie = format!("{COOKIE}={session}");
        assert!(auth.admits(&headers(&[(header::AUTHORIZATION, "Bearer s3cret")])));
        assert!(auth.admits(&headers(&[(header::COOKIE, &cookie)])));
        assert!(!auth.admits(&headers(&[(header::AUTHORIZATION, "Bearer s3cre")])));
        assert!(!auth.admits(&headers(&[(header::COOKIE, "monorange_session=s3cret")])));
        assert!(!auth.admits(&HeaderMap::new()));
        assert!(Auth::new(None, HOUR).admits(&HeaderMap::new()), "no token, no check");
    }

    #[test]
    fn under_tls_the_cookie_is_secure_host_only_and_the_plain_one_is_not_taken() {
        let auth = Auth::new(Some("s3cret".into()), HOUR).secure(true);
        let set = auth.sign_in().unwrap();
        assert!(set.starts_with("__Host-monorange_session="), "{set}");
        assert!(
            set.contains("; Secure;") && set.contains("Path=/") && !set.contains("Domain"),
            "{set}"
        );
        let id = set.split(['=', ';']).nth(1).unwrap();
        assert!(auth.admits(&headers(&[(header::COOKIE, &format!("__Host-monorange_session={id}"))])));
        assert!(!auth.admits(&headers(&[(header::COOKIE, &format!("monorange_session={id}"))])));
        let plain = Auth::new(Some("s3cret".into()), HOUR).sign_in().unwrap();
        assert!(
            plain.starts_with("monorange_session=") && !plain.contains("Secure"),
            "{plain}"
        );
    }

    #[test]
    fn tokens_and_sessions_match_only_exactly() {
        let auth = Auth::new(Some("s3cret".into()), HOUR);
        assert!(auth.is_token("s3cret"));
        assert!(!auth.is_token("s3cre") && !auth.is_token("s3cret2") && !auth.is_token(""));
        let session = auth.sessions.issue(Instant::now()).unwrap();
        assert!(auth.is_session(&session));
        assert!(!auth.is_session("s3cret"));
        assert!(!auth.is_session(&session[..63]));
    }
}
