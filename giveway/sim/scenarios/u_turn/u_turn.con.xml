<connections>
    <connection from="EB_in" to="EB_out" fromLane="0" toLane="0"/>
    <connection from="EB_in" to="median" fromLane="1" toLane="0"/>
    <connection from="median" to="WB_out" fromLane="0" toLane="0"/>
    <connection from="WB_in" to="WB_out" fromLane="0" toLane="0"/>
</connections>
