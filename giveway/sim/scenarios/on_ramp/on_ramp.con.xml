<connections>
    <connection from="AM" to="MB" fromLane="0" toLane="0"/>
    <connection from="AM" to="MB" fromLane="1" toLane="1"/>
    <connection from="RM" to="MB" fromLane="0" toLane="0"/>
</connections>
