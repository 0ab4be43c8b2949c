use super::*;

const A: AgentId = AgentId(0);
const B: AgentId = AgentId(1);
const C: AgentId = AgentId(2);

fn beacon(pos: Pos, offsets: Vec<(AgentId, Pos)>) -> Beacon {
    Beacon {
        pos,
        goal: None,
        offsets,
        proposals: Vec::new(),
    }
}

#[test]
fn rendezvous_gives_the_exact_offset() {
    // True starts: A at (10, 5), B at (4, 9). At tick 7 A stands at (3, 2) in its frame
    // (true (13, 7)) and sees B east of it, at A-frame (4, 2) = true (14, 7); B's beacon of
    // tick 7 says B is at (10, −2) in its frame (true (14, 7)). offset(B) = (4, 2) − (10, −2)
    // = (−6, 4) = B's start (4, 9) − A's start (10, 5).
    let mut sut = Alignment::default();
    sut.saw(Tick(7), B, Pos::new(4, 2));
    let found = sut.heard(A, B, Tick(7), &beacon(Pos::new(10, -2), vec![]));
    assert_eq!(found, vec![(B, Method::Rendezvous)]);
    assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
    assert_eq!(sut.found_at(B), Some(Tick(7)));
}

#[test]
fn a_beacon_of_another_tick_does_not_align() {
    let mut sut = Alignment::default();
    sut.saw(Tick(7), B, Pos::new(4, 2));
    assert!(sut
        .heard(A, B, Tick(8), &beacon(Pos::new(11, -2), vec![]))
        .is_empty());
    assert_eq!(sut.offset(B), None);
}

#[test]
fn offsets_compose_transitively() {
    // A knows B at (−6, 4); B knows C at (2, 3) (C's origin in B's frame), so C's origin in
    // A's frame is (2, 3) + (−6, 4) = (−4, 7).
    let mut sut = Alignment::default();
    sut.saw(Tick(7), B, Pos::new(4, 2));
    sut.heard(A, B, Tick(7), &beacon(Pos::new(10, -2), vec![]));
    let found = sut.heard(
        A,
        B,
        Tick(9),
        &beacon(
            Pos::new(10, -1),
            vec![(C, Pos::new(2, 3)), (A, Pos::new(6, -4))],
        ),
    );
    assert_eq!(
        found,
        vec![(C, Method::Relayed)],
        "its own entry is skipped"
    );
    assert_eq!(sut.offset(C), Some(Pos::new(-4, 7)));
    assert_eq!(sut.offset(A), None);
}

#[test]
fn a_peer_listing_my_origin_gives_its_offset() {
    // B's beacon says my (A's) origin is at (6, −4) in B's frame: B's origin is at
    // (−6, 4) in mine.
    let mut sut = Alignment::default();
    let found = sut.heard(
        A,
        B,
        Tick(3),
        &beacon(Pos::new(0, 0), vec![(A, Pos::new(6, -4))]),
    );
    assert_eq!(found, vec![(B, Method::Mirrored)]);
    assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
}

#[test]
fn proposals_are_taken_only_when_both_sides_agree() {
    let mut sut = Alignment::default();
    sut.propose(B, Some(Pos::new(-6, 4)));
    assert_eq!(sut.proposals(), vec![(B, Pos::new(-6, 4))]);
    let with = |p: Pos| Beacon {
        pos: Pos::new(0, 0),
        goal: None,
        offsets: vec![],
        proposals: vec![(A, p)],
    };
    // B proposes another offset for me: nothing is taken.
    assert!(sut.heard(A, B, Tick(4), &with(Pos::new(5, -4))).is_empty());
    assert_eq!(sut.offset(B), None);
    // B proposes the mirror of mine: both fits agree, it is taken and my proposal dropped.
    let found = sut.heard(A, B, Tick(5), &with(Pos::new(6, -4)));
    assert_eq!(found, vec![(B, Method::Cleaning)]);
    assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
    assert!(sut.proposals().is_empty());
    // A withdrawn proposal is not taken.
    sut.propose(C, Some(Pos::new(1, 1)));
    sut.propose(C, None);
    let c = Beacon {
        proposals: vec![(A, Pos::new(-1, -1))],
        ..with(Pos::new(0, 0))
    };
    assert!(sut.heard(A, C, Tick(6), &c).is_empty());
}

/// A fourth agent, for the group tests (whose true origins are A at (3, 7), B at (10, 0)
/// and C at (0, 0)).
const D: AgentId = AgentId(3);

#[test]
fn a_peers_proposals_place_its_origin_here_directly_first() {
    // I am C at (0, 0) and know B at (10, 0). A's beacon proposes B at (7, −7), D (whom I
    // do not know) at (1, 1) and me at (−3, −7) in A's frame: A's origin is at
    // −(−3, −7) = (3, 7) by the proposal for me, and at (10, 0) − (7, −7) = (3, 7) through B.
    let mut sut = Alignment::default();
    sut.told(Tick(1), &[(B, Pos::new(10, 0))]);
    let from_a = Beacon {
        pos: Pos::new(0, 0),
        goal: None,
        offsets: vec![],
        proposals: vec![
            (B, Pos::new(7, -7)),
            (D, Pos::new(1, 1)),
            (C, Pos::new(-3, -7)),
        ],
    };
    assert_eq!(
        sut.implied_by(C, &from_a),
        vec![(Pos::new(3, 7), false), (Pos::new(3, 7), true)]
    );
}

#[test]
fn an_agent_of_the_peers_group_can_confirm_a_proposal() {
    // I am C and know B's origin at k = (10, 0). A proposes B's origin in its frame at
    // p = (10, 0) − (3, 7) = (7, −7); my own evidence put A's origin at y = k − p = (3, 7)
    // in mine, and I proposed that. A's proposal and mine agree through B: I take A.
    let mut sut = Alignment::default();
    sut.told(Tick(1), &[(B, Pos::new(10, 0))]);
    sut.propose(A, Some(Pos::new(3, 7)));
    let from_a = |p: Pos| Beacon {
        pos: Pos::new(0, 0),
        goal: None,
        offsets: vec![],
        proposals: vec![(B, p)],
    };
    // A puts B one column off: the two fits disagree, nothing is taken.
    assert!(sut
        .heard(C, A, Tick(4), &from_a(Pos::new(8, -7)))
        .is_empty());
    assert_eq!(sut.offset(A), None);
    let found = sut.heard(C, A, Tick(5), &from_a(Pos::new(7, -7)));
    assert_eq!(found, vec![(A, Method::Cleaning)]);
    assert_eq!(sut.offset(A), Some(Pos::new(3, 7)));
    assert!(sut.proposals().is_empty());
}

#[test]
fn a_proposal_confirmed_by_the_peers_group_places_the_whole_group() {
    // I am A and proposed B's origin at (7, −7) in my frame. C knows B at (10, 0) and,
    // from its own evidence, proposes my origin at (3, 7) in its frame: C's origin is at
    // (−3, −7) in mine, which puts B at (10, 0) + (−3, −7) = (7, −7), my proposal. I take
    // C, then B (relayed through C) and D (which C also knows, at (4, 4)).
    let from_c = |b_at: Pos| Beacon {
        pos: Pos::new(0, 0),
        goal: None,
        offsets: vec![(B, b_at), (D, Pos::new(4, 4))],
        proposals: vec![(A, Pos::new(3, 7))],
    };
    let mut sut = Alignment::default();
    sut.propose(B, Some(Pos::new(7, -7)));
    // C knows B elsewhere: the fits disagree.
    assert!(sut
        .heard(A, C, Tick(4), &from_c(Pos::new(11, 0)))
        .is_empty());
    let found = sut.heard(A, C, Tick(5), &from_c(Pos::new(10, 0)));
    assert_eq!(
        found,
        vec![
            (C, Method::Cleaning),
            (B, Method::Relayed),
            (D, Method::Relayed)
        ]
    );
    assert_eq!(sut.offset(C), Some(Pos::new(-3, -7)));
    assert_eq!(sut.offset(B), Some(Pos::new(7, -7)));
    assert_eq!(sut.offset(D), Some(Pos::new(1, -3)));
    assert!(
        sut.proposals().is_empty(),
        "B's proposal is dropped once B is known"
    );
}

/// A (me) matched B at (2, 0), wrongly; B's beacon listed C at (5, 5) and D at (−1, 3), so A
/// holds C at (7, 5) and D at (1, 3), both relayed through B.
fn with_a_wrong_match() -> Alignment {
    let mut sut = Alignment::default();
    assert!(sut.matched(Tick(3), B, Pos::new(2, 0)));
    let b = beacon(
        Pos::new(0, 0),
        vec![(C, Pos::new(5, 5)), (D, Pos::new(-1, 3))],
    );
    sut.heard(A, B, Tick(4), &b);
    assert_eq!(sut.offset(C), Some(Pos::new(7, 5)));
    assert_eq!(sut.offset(D), Some(Pos::new(1, 3)));
    sut
}

#[test]
fn a_retracted_offset_takes_the_offsets_relayed_through_it_and_is_refused_after() {
    let mut sut = with_a_wrong_match();
    assert!(sut.matched(Tick(5), AgentId(9), Pos::new(1, 1)));
    let mut gone = sut.retract(B, Tick(20));
    gone[1..].sort();
    assert_eq!(gone, vec![B, C, D]);
    assert_eq!(sut.count(), 1, "agent 9, matched on its own, stays");
    let h = sut.history();
    assert_eq!(h.len(), 3);
    assert_eq!(
        (h[0].peer, h[0].offset, h[0].method),
        (B, Pos::new(2, 0), Method::Matched)
    );
    assert_eq!((h[0].found, h[0].at), (Tick(3), Tick(20)));
    assert_eq!(h[1].method, Method::Relayed);
    assert_eq!(sut.retractions().len(), 3);
    // The same wrong fit again is refused; B's beacon relays nothing without an offset.
    assert!(!sut.matched(Tick(30), B, Pos::new(2, 0)));
    assert!(sut.refuses(C, Pos::new(7, 5)));
    // A rendezvous is exact and is taken whatever was refused.
    sut.saw(Tick(40), B, Pos::new(2, 0));
    let found = sut.heard(A, B, Tick(40), &beacon(Pos::new(0, 0), vec![]));
    assert_eq!(found, vec![(B, Method::Rendezvous)]);
    assert_eq!(sut.retract(AgentId(7), Tick(41)), Vec::<AgentId>::new());
}

#[test]
fn a_peers_retraction_takes_what_places_a_peer_as_its_retracted_offset_did() {
    let mut sut = with_a_wrong_match();
    // B says its offset of C, (5, 5) in B's frame, was wrong: A's (7, 5) = (5, 5) + (2, 0)
    // rests on it. B's retraction of D at another offset does not touch A's D.
    let list = [(C, Pos::new(5, 5)), (D, Pos::new(0, 3))];
    assert_eq!(sut.hear_retractions(A, B, &list, Tick(9)), vec![C]);
    assert_eq!(sut.offset(C), None);
    assert_eq!(sut.offset(D), Some(Pos::new(1, 3)));
    assert_eq!(sut.offset(B), Some(Pos::new(2, 0)));
    // From a peer it does not know, a retraction means nothing.
    assert!(sut
        .hear_retractions(A, C, &[(D, Pos::new(-1, 3))], Tick(9))
        .is_empty());
    // An offset matched here that places a peer where B's retracted one did goes too; one
    // found side by side stays.
    assert!(sut.matched(Tick(10), AgentId(8), Pos::new(4, 4)));
    sut.saw(Tick(11), AgentId(9), Pos::new(1, 0));
    sut.heard(A, AgentId(9), Tick(11), &beacon(Pos::new(0, 0), vec![]));
    let list = [(AgentId(8), Pos::new(2, 4)), (AgentId(9), Pos::new(-1, 0))];
    assert_eq!(
        sut.hear_retractions(A, B, &list, Tick(12)),
        vec![AgentId(8)]
    );
    assert_eq!(sut.offset(AgentId(9)), Some(Pos::new(1, 0)));
}

#[test]
fn a_peer_taking_back_my_origin_takes_its_mirrored_offset() {
    let mut sut = Alignment::default();
    // B listed my origin at (4, −1) in its frame, so B's origin is at (−4, 1) in mine.
    sut.heard(
        A,
        B,
        Tick(2),
        &beacon(Pos::new(0, 0), vec![(A, Pos::new(4, -1))]),
    );
    assert_eq!(sut.offset(B), Some(Pos::new(-4, 1)));
    let gone = sut.hear_retractions(A, B, &[(A, Pos::new(4, -1))], Tick(8));
    assert_eq!(gone, vec![B]);
    // B listing me at that offset again is not taken.
    sut.heard(
        A,
        B,
        Tick(9),
        &beacon(Pos::new(0, 0), vec![(A, Pos::new(4, -1))]),
    );
    assert_eq!(sut.offset(B), None);
}
