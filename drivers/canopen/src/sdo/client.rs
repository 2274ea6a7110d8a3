//! The SDO client: one transfer at a time over the wire format of [`super`], each response
//! awaited within its timeout; expedited or segmented by the value's size, aborts both ways.

use super::*;

/// What a finished transfer gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Done {
    /// The uploaded value (an expedited upload).
    Uploaded(Address, Value),
    /// The uploaded bytes (a segmented upload).
    UploadedBytes(Address, Vec<u8>),
    /// The download was confirmed.
    Downloaded(Address),
}

/// Where a pending transfer is.
#[derive(Debug, Clone)]
pub(crate) enum Phase {
    /// The initiate was sent; its response is awaited.
    Initiated,
    /// Segmented upload: the segment request with this toggle was sent.
    Uploading { toggle: bool, size: Option<u32> },
    /// Segmented download: the segment with this toggle was sent, `sent` bytes so far.
    Downloading { toggle: bool, sent: usize },
}

#[derive(Debug, Clone)]
pub(crate) struct Transfer {
    request: Request,
    address: Address,
    phase: Phase,
    /// When the last frame of the transfer was sent (each response has the full timeout).
    since: Duration,
    /// Segmented upload: the bytes so far; segmented download: all the bytes to send.
    data: Vec<u8>,
}

/// The SDO client of one server node: one transfer at a time, expedited or segmented, with a
/// timeout on every response after which it aborts with 0x05040000 (CiA 301 §7.2.4.3.17).
#[derive(Debug, Clone)]
pub struct SdoClient {
    node: NodeId,
    timeout: Duration,
    pending: Option<Transfer>,
    /// The next frame of a segmented transfer, sent by the owner ([`SdoClient::take_outgoing`]).
    outgoing: Option<Frame>,
}

impl SdoClient {
    /// A client for `node` that waits `timeout` for each response.
    pub fn new(node: NodeId, timeout: Duration) -> Self {
        Self {
            node,
            timeout,
            pending: None,
            outgoing: None,
        }
    }

    /// The server node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// True while a transfer waits for a response.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Starts a transfer: the request frame to send. An upload becomes segmented when the
    /// server answers so; the next segment requests come from [`SdoClient::take_outgoing`].
    pub fn start(&mut self, request: Request, now: Duration) -> Result<Frame, SdoError> {
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        match request {
            Request::Upload(a) | Request::Download(a, _) => {
                self.pending = Some(Transfer {
                    request,
                    address: a,
                    phase: Phase::Initiated,
                    since: now,
                    data: Vec::new(),
                });
            }
            Request::Abort(..) => {}
            Request::DownloadInitiate(..)
            | Request::DownloadSegment(_)
            | Request::UploadSegment(_) => {
                // The segments belong to a transfer the client runs itself
                // ([`SdoClient::start_download`] for a segmented download).
                let f = request.frame(self.node);
                return Err(SdoError::Command {
                    id: f.id(),
                    cs: f.data()[0],
                });
            }
        }
        Ok(request.frame(self.node))
    }

    /// Starts a download of `data`: expedited for 1-4 bytes, segmented for more (up to
    /// [`MAX_SEGMENTED`]). Returns the initiate frame.
    pub fn start_download(
        &mut self,
        address: Address,
        data: &[u8],
        now: Duration,
    ) -> Result<Frame, SdoError> {
        if let Some(v) = Value::new(data) {
            return self.start(Request::Download(address, v), now);
        }
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        if data.is_empty() || data.len() > MAX_SEGMENTED {
            return Err(SdoError::Size {
                node: self.node.get(),
                address,
                expected: format!("1..={MAX_SEGMENTED} bytes to download"),
                found: data.len(),
            });
        }
        let request = Request::DownloadInitiate(address, data.len() as u32);
        self.pending = Some(Transfer {
            request,
            address,
            phase: Phase::Initiated,
            since: now,
            data: data.to_vec(),
        });
        Ok(request.frame(self.node))
    }

    /// The next frame of a segmented transfer, if one is due.
    pub fn take_outgoing(&mut self) -> Option<Frame> {
        self.outgoing.take()
    }

    /// Feeds a frame from the bus at `now`: `None` if it is not this server's SDO response,
    /// nothing is pending, or a segmented transfer goes on (its next frame is then in
    /// [`SdoClient::take_outgoing`]); else the transfer's result (which ends it).
    pub fn on_frame(&mut self, frame: &Frame, now: Duration) -> Option<Result<Done, SdoError>> {
        if frame.id() != cob::SDO_TX + self.node.get() as u16 {
            return None;
        }
        let t = self.pending.take()?;
        let response = match self.check_response(frame, t.address) {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        let (node, address) = (self.node.get(), t.address);
        let kind = |expected: &'static str| SdoError::Kind {
            node,
            address,
            expected,
            found: response,
        };
        match (t.request, t.phase.clone(), response) {
            (Request::Upload(_), Phase::Initiated, Response::Uploaded(a, v)) => {
                Some(Ok(Done::Uploaded(a, v)))
            }
            (Request::Upload(_), Phase::Initiated, Response::UploadInitiated(_, size)) => {
                self.upload_initiated(t, size, now)
            }
            (Request::Upload(_), Phase::Uploading { toggle, size }, Response::UploadSegment(g)) => {
                self.upload_segment(t, toggle, size, g, now)
            }
            (Request::Download(..), Phase::Initiated, Response::Downloaded(a)) => {
                Some(Ok(Done::Downloaded(a)))
            }
            (Request::DownloadInitiate(..), Phase::Initiated, Response::Downloaded(_)) => {
                self.download_initiated(t, now)
            }
            (
                Request::DownloadInitiate(..),
                Phase::Downloading { toggle, sent },
                Response::DownloadSegmentAck(acked),
            ) => self.download_segment_acked(t, toggle, sent, acked, now),
            (Request::Upload(_), ..) => Some(Err(kind("upload"))),
            _ => Some(Err(kind("download"))),
        }
    }

    /// `frame` decoded as the response to the transfer of `expected`: an abort, or a response
    /// about another object, is the transfer's error.
    fn check_response(&self, frame: &Frame, expected: Address) -> Result<Response, SdoError> {
        let node = self.node.get();
        let response = Response::decode(frame)?;
        if let Response::Abort(found, code) = response {
            return Err(if found == expected {
                SdoError::Aborted {
                    node,
                    address: found,
                    code,
                }
            } else {
                SdoError::Mismatch {
                    node,
                    expected,
                    found,
                }
            });
        }
        if let Some(found) = response.address()
            && found != expected
        {
            return Err(SdoError::Mismatch {
                node,
                expected,
                found,
            });
        }
        Ok(response)
    }

    /// The server initiated a segmented upload of `size` bytes (if indicated): requests the
    /// first segment, or aborts (0x05040005) one larger than [`MAX_SEGMENTED`].
    fn upload_initiated(
        &mut self,
        t: Transfer,
        size: Option<u32>,
        now: Duration,
    ) -> Option<Result<Done, SdoError>> {
        if size.is_some_and(|n| n as usize > MAX_SEGMENTED) {
            self.send_abort(t.address, AbortCode(0x0504_0005));
            return Some(Err(SdoError::Size {
                node: self.node.get(),
                address: t.address,
                expected: format!("at most {MAX_SEGMENTED} bytes"),
                found: size.unwrap_or(0) as usize,
            }));
        }
        let next = Request::UploadSegment(false).frame(self.node);
        let phase = Phase::Uploading {
            toggle: false,
            size,
        };
        self.continue_with(t, phase, next, now)
    }

    /// Segment `g` of a segmented upload that awaited `toggle` (of `size` bytes if indicated): the bytes if it was the
    /// last, else the request of the next; a wrong toggle or size ends the transfer (with an
    /// abort when it is a wrong toggle or too many bytes).
    fn upload_segment(
        &mut self,
        mut t: Transfer,
        toggle: bool,
        size: Option<u32>,
        g: Segment,
        now: Duration,
    ) -> Option<Result<Done, SdoError>> {
        if g.toggle != toggle {
            return self.toggle_error(t.address, toggle);
        }
        t.data.extend_from_slice(g.data());
        let over = t.data.len() > MAX_SEGMENTED || size.is_some_and(|n| t.data.len() > n as usize);
        if over || (g.last && size.is_some_and(|n| t.data.len() != n as usize)) {
            if over {
                self.send_abort(t.address, AbortCode(0x0504_0005));
            }
            return Some(Err(SdoError::Size {
                node: self.node.get(),
                address: t.address,
                expected: size.map_or(format!("at most {MAX_SEGMENTED} bytes"), |n| {
                    format!("the {n} bytes indicated")
                }),
                found: t.data.len(),
            }));
        }
        if g.last {
            return Some(Ok(Done::UploadedBytes(t.address, t.data)));
        }
        let next = Request::UploadSegment(!toggle).frame(self.node);
        let phase = Phase::Uploading {
            toggle: !toggle,
            size,
        };
        self.continue_with(t, phase, next, now)
    }

    /// The server accepted a segmented download: sends the first segment.
    fn download_initiated(&mut self, t: Transfer, now: Duration) -> Option<Result<Done, SdoError>> {
        let n = t.data.len().min(7);
        let g = Segment::new(false, n == t.data.len(), &t.data[..n]).expect("<= 7");
        let next = Request::DownloadSegment(g).frame(self.node);
        let phase = Phase::Downloading {
            toggle: false,
            sent: n,
        };
        self.continue_with(t, phase, next, now)
    }

    /// The server acknowledged the segment with toggle `acked` of a segmented download at
    /// `toggle` with `sent` bytes sent: done if all bytes are sent, else the next segment; a wrong toggle
    /// aborts the transfer.
    fn download_segment_acked(
        &mut self,
        t: Transfer,
        toggle: bool,
        sent: usize,
        acked: bool,
        now: Duration,
    ) -> Option<Result<Done, SdoError>> {
        if acked != toggle {
            return self.toggle_error(t.address, toggle);
        }
        if sent == t.data.len() {
            return Some(Ok(Done::Downloaded(t.address)));
        }
        let n = (t.data.len() - sent).min(7);
        let last = sent + n == t.data.len();
        let g = Segment::new(!toggle, last, &t.data[sent..sent + n]).expect("<= 7");
        let next = Request::DownloadSegment(g).frame(self.node);
        let phase = Phase::Downloading {
            toggle: !toggle,
            sent: sent + n,
        };
        self.continue_with(t, phase, next, now)
    }

    /// Goes on with `t` in `phase`: `next` is its next frame to send, and its response has
    /// the full timeout from `now`.
    fn continue_with(
        &mut self,
        mut t: Transfer,
        phase: Phase,
        next: Frame,
        now: Duration,
    ) -> Option<Result<Done, SdoError>> {
        self.outgoing = Some(next);
        t.phase = phase;
        t.since = now;
        self.pending = Some(t);
        None
    }

    /// Queues the abort with `code` of the transfer of `address`.
    fn send_abort(&mut self, address: Address, code: AbortCode) {
        self.outgoing = Some(Request::Abort(address, code).frame(self.node));
    }

    /// A segment with the wrong toggle (`expected` awaited): queues the abort (0x05030000) and
    /// ends the transfer with the error.
    fn toggle_error(&mut self, address: Address, expected: bool) -> Option<Result<Done, SdoError>> {
        self.send_abort(address, AbortCode(0x0503_0000));
        Some(Err(SdoError::Toggle {
            node: self.node.get(),
            address,
            expected: expected as u8,
        }))
    }

    /// At `now`: if the pending transfer has timed out, ends it and returns the error and the
    /// abort frame to send.
    pub fn poll(&mut self, now: Duration) -> Option<(SdoError, Frame)> {
        let t = self.pending.as_ref()?;
        if now.saturating_sub(t.since) <= self.timeout {
            return None;
        }
        let address = t.address;
        self.pending = None;
        self.outgoing = None;
        let abort = Request::Abort(address, AbortCode::TIMEOUT).frame(self.node);
        Some((
            SdoError::Timeout {
                node: self.node.get(),
                address,
                timeout: self.timeout,
            },
            abort,
        ))
    }
}
