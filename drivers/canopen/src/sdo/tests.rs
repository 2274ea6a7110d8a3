use super::*;

fn node() -> NodeId {
    NodeId::new(5).unwrap()
}

#[test]
fn expedited_command_bytes_are_cia_301s() {
    // Worked values: download of 1/2/3/4 bytes = 0x2F/0x2B/0x27/0x23, upload request 0x40,
    // upload response of 2 bytes 0x4B, download response 0x60, abort 0x80.
    let a = addr(0x6040, 0);
    for (v, cs) in [
        (Value::u8(1), 0x2F),
        (Value::u16(1), 0x2B),
        (Value::new(&[1, 2, 3]).unwrap(), 0x27),
        (Value::u32(1), 0x23),
    ] {
        let f = Request::Download(a, v).frame(node());
        assert_eq!((f.id(), f.data()[0]), (0x605, cs));
        assert_eq!(Request::decode(&f), Ok(Request::Download(a, v)));
    }
    let f = Request::Upload(a).frame(node());
    assert_eq!(f.data(), &[0x40, 0x40, 0x60, 0, 0, 0, 0, 0]);
    let f = Response::Uploaded(a, Value::u16(0x0237)).frame(node());
    assert_eq!(
        (f.id(), f.data()),
        (0x585, &[0x4B, 0x40, 0x60, 0, 0x37, 0x02, 0, 0][..])
    );
    assert_eq!(Response::Downloaded(a).frame(node()).data()[0], 0x60);
    let f = Response::Abort(a, AbortCode::NO_OBJECT).frame(node());
    assert_eq!(f.data(), &[0x80, 0x40, 0x60, 0, 0, 0, 0x02, 0x06]);
}

#[test]
fn bad_sdo_frames_are_errors() {
    let short = Frame::new(0x585, &[0x60, 0x40, 0x60]).unwrap();
    assert!(matches!(
        Response::decode(&short),
        Err(SdoError::Length { len: 3, .. })
    ));
    // Block transfer (scs 5, 6) and an unknown scs 7 are not implemented.
    for cs in [0xA0u8, 0xC0, 0xE0] {
        let f = Frame::new(0x585, &[cs, 0x40, 0x60, 0, 0, 0, 0, 0]).unwrap();
        assert!(
            matches!(Response::decode(&f), Err(SdoError::Command { .. })),
            "{cs:#x}"
        );
    }
    // A block download initiate (ccs 6) is not accepted by the server side; neither is an
    // initiate download with neither e nor s.
    for cs in [0xC0u8, 0x20] {
        let f = Frame::new(0x605, &[cs, 0x40, 0x60, 0, 8, 0, 0, 0]).unwrap();
        assert!(
            matches!(Request::decode(&f), Err(SdoError::Command { .. })),
            "{cs:#x}"
        );
    }
}

#[test]
fn segmented_command_bytes_are_cia_301s() {
    // CiA 301 §7.2.4.3.4-7: initiate download with size 0x21, segment t n c, upload
    // segment request 0x60 | t << 4, download segment response 0x20 | t << 4, segmented
    // initiate upload response 0x41 with the size in bytes 4-7.
    let a = addr(0x1008, 0);
    let f = Request::DownloadInitiate(a, 10).frame(node());
    assert_eq!(f.data(), &[0x21, 0x08, 0x10, 0, 10, 0, 0, 0]);
    let g = Segment::new(true, true, b"abc").unwrap();
    let f = Request::DownloadSegment(g).frame(node());
    assert_eq!(
        f.data(),
        &[0x10 | (4 << 1) | 1, b'a', b'b', b'c', 0, 0, 0, 0]
    );
    assert_eq!(Request::decode(&f), Ok(Request::DownloadSegment(g)));
    let full = Segment::new(false, false, b"1234567").unwrap();
    let f = Response::UploadSegment(full).frame(node());
    assert_eq!(f.data(), &[0x00, b'1', b'2', b'3', b'4', b'5', b'6', b'7']);
    assert_eq!(Response::decode(&f), Ok(Response::UploadSegment(full)));
    assert_eq!(Request::UploadSegment(true).frame(node()).data()[0], 0x70);
    assert_eq!(
        Response::DownloadSegmentAck(true).frame(node()).data()[0],
        0x30
    );
    let f = Response::UploadInitiated(a, Some(29)).frame(node());
    assert_eq!(f.data(), &[0x41, 0x08, 0x10, 0, 29, 0, 0, 0]);
    assert_eq!(
        Response::decode(&f),
        Ok(Response::UploadInitiated(a, Some(29)))
    );
    assert!(Segment::new(false, false, &[0; 8]).is_none());
}

/// A client against a scripted server: what it sends for each response.
fn exchange(
    c: &mut SdoClient,
    responses: &[Response],
) -> (Vec<Frame>, Option<Result<Done, SdoError>>) {
    let mut sent = Vec::new();
    for (i, r) in responses.iter().enumerate() {
        let out = c.on_frame(&r.frame(node()), Duration::from_millis(i as u64));
        sent.extend(c.take_outgoing());
        if out.is_some() {
            return (sent, out);
        }
    }
    (sent, None)
}

#[test]
fn a_segmented_upload_collects_its_segments_and_checks_toggle_and_size() {
    let a = addr(0x1008, 0);
    let seg = |t, c, d: &[u8]| Response::UploadSegment(Segment::new(t, c, d).unwrap());
    let mut c = SdoClient::new(node(), Duration::from_millis(50));
    c.start(Request::Upload(a), Duration::ZERO).unwrap();
    let (sent, done) = exchange(
        &mut c,
        &[
            Response::UploadInitiated(a, Some(10)),
            seg(false, false, b"0123456"),
            seg(true, true, b"789"),
        ],
    );
    assert_eq!(
        done,
        Some(Ok(Done::UploadedBytes(a, b"0123456789".to_vec())))
    );
    let cs: Vec<u8> = sent.iter().map(|f| f.data()[0]).collect();
    assert_eq!(cs, [0x60, 0x70]);
    assert!(!c.busy());
    // A toggle that does not alternate: abort 0x05030000.
    c.start(Request::Upload(a), Duration::ZERO).unwrap();
    let (sent, done) = exchange(
        &mut c,
        &[
            Response::UploadInitiated(a, Some(10)),
            seg(false, false, b"0123456"),
            seg(false, true, b"789"),
        ],
    );
    assert!(
        matches!(done, Some(Err(SdoError::Toggle { expected: 1, .. }))),
        "{done:?}"
    );
    assert_eq!(
        sent.last().unwrap().data(),
        &[0x80, 0x08, 0x10, 0, 0, 0, 0x03, 0x05]
    );
    // Fewer bytes than indicated, and an object over the limit (abort 0x05040005).
    c.start(Request::Upload(a), Duration::ZERO).unwrap();
    let (_, done) = exchange(
        &mut c,
        &[
            Response::UploadInitiated(a, Some(10)),
            seg(false, true, b"01"),
        ],
    );
    assert!(
        matches!(done, Some(Err(SdoError::Size { found: 2, .. }))),
        "{done:?}"
    );
    c.start(Request::Upload(a), Duration::ZERO).unwrap();
    let (sent, done) = exchange(
        &mut c,
        &[Response::UploadInitiated(a, Some(MAX_SEGMENTED as u32 + 1))],
    );
    assert!(matches!(done, Some(Err(SdoError::Size { .. }))), "{done:?}");
    assert_eq!(&sent[0].data()[4..], &[0x05, 0, 0x04, 0x05]);
    // A silent server mid-transfer: each response has its own timeout.
    c.start(Request::Upload(a), Duration::ZERO).unwrap();
    exchange(&mut c, &[Response::UploadInitiated(a, Some(10))]);
    assert!(c.poll(Duration::from_millis(50)).is_none());
    assert!(matches!(
        c.poll(Duration::from_millis(51)),
        Some((SdoError::Timeout { .. }, _))
    ));
}

#[test]
fn a_segmented_download_sends_its_segments_in_turn() {
    let a = addr(0x2001, 0);
    let mut c = SdoClient::new(node(), Duration::from_millis(50));
    let f = c
        .start_download(a, b"left wheel 1", Duration::ZERO)
        .unwrap();
    assert_eq!(f.data(), &[0x21, 0x01, 0x20, 0, 12, 0, 0, 0]);
    let (sent, done) = exchange(
        &mut c,
        &[
            Response::Downloaded(a),
            Response::DownloadSegmentAck(false),
            Response::DownloadSegmentAck(true),
        ],
    );
    assert_eq!(done, Some(Ok(Done::Downloaded(a))));
    assert_eq!(
        sent[0].data(),
        &[0x00, b'l', b'e', b'f', b't', b' ', b'w', b'h']
    );
    assert_eq!(
        sent[1].data(),
        &[0x10 | (2 << 1) | 1, b'e', b'e', b'l', b' ', b'1', 0, 0]
    );
    // 1-4 bytes go expedited; an empty or oversized download is refused before sending.
    let f = c.start_download(a, b"ab", Duration::ZERO).unwrap();
    assert_eq!(f.data()[0], 0x2B);
    exchange(&mut c, &[Response::Downloaded(a)]);
    assert!(matches!(
        c.start_download(a, &[], Duration::ZERO),
        Err(SdoError::Size { .. })
    ));
    // A wrong toggle in the acknowledgement aborts.
    c.start_download(a, b"left wheel 1", Duration::ZERO)
        .unwrap();
    let (_, done) = exchange(
        &mut c,
        &[Response::Downloaded(a), Response::DownloadSegmentAck(true)],
    );
    assert!(
        matches!(done, Some(Err(SdoError::Toggle { .. }))),
        "{done:?}"
    );
}

#[test]
fn the_client_reports_aborts_mismatches_and_timeouts() {
    let ms = Duration::from_millis;
    let a = addr(0x6041, 0);
    let mut c = SdoClient::new(node(), ms(50));
    c.start(Request::Upload(a), ms(0)).unwrap();
    assert!(matches!(
        c.start(Request::Upload(a), ms(1)),
        Err(SdoError::Busy { .. })
    ));
    // Another node's response is not ours.
    let other = Response::Uploaded(a, Value::u16(7)).frame(NodeId::new(6).unwrap());
    assert_eq!(c.on_frame(&other, ms(1)), None);
    let abort = Response::Abort(a, AbortCode(0x0606_0000)).frame(node());
    let err = c.on_frame(&abort, ms(1)).unwrap().unwrap_err();
    assert!(err.to_string().contains("hardware error"), "{err}");
    c.start(Request::Upload(a), ms(0)).unwrap();
    let wrong = Response::Uploaded(addr(0x6064, 0), Value::u32(1)).frame(node());
    assert!(matches!(
        c.on_frame(&wrong, ms(1)),
        Some(Err(SdoError::Mismatch { .. }))
    ));
    c.start(Request::Download(a, Value::u16(6)), ms(100))
        .unwrap();
    assert!(c.poll(ms(150)).is_none());
    let (e, f) = c.poll(ms(151)).unwrap();
    assert!(matches!(e, SdoError::Timeout { .. }));
    assert_eq!(f.data(), &[0x80, 0x41, 0x60, 0, 0, 0, 0x04, 0x05]);
    assert!(!c.busy());
    let unknown = AbortCode(0x1234_5678).to_string();
    assert!(unknown.contains("not a CiA 301 abort code"), "{unknown}");
}
