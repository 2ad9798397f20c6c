<connections>
    <connection from="WC" to="CE" fromLane="0" toLane="0"/>
    <connection from="WC" to="CS" fromLane="0" toLane="0"/>
    <connection from="WC" to="CN" fromLane="1" toLane="0"/>
    <connection from="EC" to="CW" fromLane="0" toLane="0"/>
    <connection from="EC" to="CS" fromLane="0" toLane="0"/>
    <connection from="EC" to="CN" fromLane="0" toLane="0"/>
</connections>
