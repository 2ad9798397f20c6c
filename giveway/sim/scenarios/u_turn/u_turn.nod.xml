<nodes>
    <!-- a divided road: eastbound carriageway at y=-7, westbound at y=+7, a median opening at x=0 -->
    <node id="W1" x="-200.00" y="-7.00" type="dead_end"/>
    <node id="CE" x="0.00" y="-7.00" type="priority"/>
    <node id="E1" x="200.00" y="-7.00" type="dead_end"/>
    <node id="E2" x="200.00" y="7.00" type="dead_end"/>
    <node id="CW" x="0.00" y="7.00" type="priority"/>
    <node id="W2" x="-200.00" y="7.00" type="dead_end"/>
</nodes>
